"""The `[eval]` recipe table: which runtime layers `taskspace eval` and `render` stack on a policy."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EvalConfig:
    """Runtime layers of an evaluation (none runs in training).

    Attributes:
        safety_filter: a step whose body would collide or leave the workspace is replaced by the
            feasible probe step closest in direction to it (`tscli.runtime.safety_filter`); needs
            the `direction_probes` or `action_probes` observation (the probes are the fallbacks).
            The eval reports how often it stepped in.
        stall_handover: once the tool has made no progress for `stall_handover_steps` steps (no
            new best distance by 1 mm or angle by 0.5°) and the joint-space line from the current
            joints to the goal joints is clear (obstacles, self-collision, floor, workspace), the
            joint-path base step takes over for the rest of the episode: the policy's share is 0
            (`tscli.runtime.stall_handover`). Needs the `joint_path_residual` action term; the eval
            reports how often it happened.
        stall_handover_steps: the steps without progress after which the handover acts.
        stall_handover_branches: where the joint line to the goal joints is blocked, the handover
            tries this many other IK solutions of the target (random seeds, once every
            `stall_handover_steps` stalled steps) and hands over along the quickest clear line to
            one of them that fits in the steps left; 0: it waits for the line to clear.
    """

    safety_filter: bool = False
    stall_handover: bool = False
    stall_handover_steps: int = 20
    stall_handover_branches: int = 8
