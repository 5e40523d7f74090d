"""Per-step record of a few evaluation episodes, for snapshots and GIFs replayed in PyBullet.

`TrajectoryRecorder` follows the first episode of a handful of envs of a `ReachEnv`: the joints
and tool pose before the first step and after every step, plus the episode's target and
obstacles. The env resets a finished env inside `step()`, so the final state is taken in a hook
around `ReachEnv._record`, which `step()` calls before resetting.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch

from tscli.eval.errors import EvalError


@dataclass
class EpisodeTrajectory:
    """One recorded episode (all poses in the robot's base frame).

    Attributes:
        robot_id: the robot.
        env_index: env of the evaluation it ran in (its first episode).
        q: (T + 1, n) joints before the first step and after each of the T steps.
        tool: (T + 1, 4, 4) tool poses at the same instants.
        target: (4, 4) target pose.
        obstacle_kind, obstacle_pose, obstacle_size, obstacle_valid: (K,), (K, 4, 4), (K, 3), (K,).
        workspace_lo, workspace_hi: (3,) workspace box.
        outcome: episode results (success, final_distance_m, final_angle_deg, length, ...), filled
            in by the evaluation from its episode log.
    """

    robot_id: str
    env_index: int
    q: np.ndarray
    tool: np.ndarray
    target: np.ndarray
    obstacle_kind: np.ndarray
    obstacle_pose: np.ndarray
    obstacle_size: np.ndarray
    obstacle_valid: np.ndarray
    workspace_lo: np.ndarray
    workspace_hi: np.ndarray
    outcome: dict = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """T, the number of steps taken."""
        return int(self.q.shape[0]) - 1

    def to_json(self) -> dict:
        """A JSON-ready dict (floats rounded to 1e-6)."""
        def r(a):
            return np.round(np.asarray(a, dtype=np.float64), 6).tolist()
        return {"robot_id": self.robot_id, "env_index": self.env_index, "q": r(self.q), "tool": r(self.tool),
                "target": r(self.target), "obstacle_kind": np.asarray(self.obstacle_kind).astype(int).tolist(),
                "obstacle_pose": r(self.obstacle_pose), "obstacle_size": r(self.obstacle_size),
                "obstacle_valid": np.asarray(self.obstacle_valid).astype(bool).tolist(),
                "workspace_lo": r(self.workspace_lo), "workspace_hi": r(self.workspace_hi), "outcome": self.outcome}

    @staticmethod
    def from_json(d: dict) -> "EpisodeTrajectory":
        """Inverse of `to_json`."""
        f = lambda key: np.asarray(d[key], dtype=np.float64)  # noqa: E731
        return EpisodeTrajectory(robot_id=d["robot_id"], env_index=int(d["env_index"]), q=f("q"), tool=f("tool"),
                                 target=f("target"), obstacle_kind=np.asarray(d["obstacle_kind"], dtype=np.int64),
                                 obstacle_pose=f("obstacle_pose"), obstacle_size=f("obstacle_size"),
                                 obstacle_valid=np.asarray(d["obstacle_valid"], dtype=bool),
                                 workspace_lo=f("workspace_lo"), workspace_hi=f("workspace_hi"),
                                 outcome=dict(d.get("outcome", {})))


class TrajectoryRecorder:
    """Records the first episode of envs `envs` of a single-robot `ReachEnv` (call `after_step` each step).

    Attributes:
        env: the env (its `_record` is wrapped on this instance only).
        envs: env indices followed.
        finished: env index → its completed `EpisodeTrajectory`.
    """

    def __init__(self, env, envs: Sequence[int]):
        if len(env.robots) != 1:
            raise EvalError("TrajectoryRecorder needs a single-robot env")
        self.env = env
        self.envs = [int(e) for e in envs if 0 <= int(e) < env.num_envs]
        self.finished: dict[int, EpisodeTrajectory] = {}
        self._dof = env.robots[0].kinematics.dof
        self._q: dict[int, list[np.ndarray]] = {}
        self._tool: dict[int, list[np.ndarray]] = {}
        self._scene: dict[int, dict] = {}
        self._final: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for e in self.envs:
            self._start(e)
        original = env._record

        def record_hook(done, *args, **kwargs):
            for e in self._pending():
                if bool(done[e]):
                    self._final[e] = (self._q_of(e), self._tool_of(e))
            return original(done, *args, **kwargs)

        env._record = record_hook

    def _pending(self) -> list[int]:
        return [e for e in self.envs if e not in self.finished]

    def _q_of(self, e: int) -> np.ndarray:
        return self.env.q[e, : self._dof].detach().cpu().numpy().astype(np.float64).copy()

    def _tool_of(self, e: int) -> np.ndarray:
        return self.env.tool[e].detach().cpu().numpy().astype(np.float64).copy()

    def _start(self, e: int) -> None:
        env, o = self.env, self.env.obstacles
        self._q[e] = [self._q_of(e)]
        self._tool[e] = [self._tool_of(e)]
        self._scene[e] = {
            "target": env.target[e].detach().cpu().numpy().astype(np.float64).copy(),
            "kind": o.kind[e].cpu().numpy().copy(), "pose": o.pose[e].cpu().numpy().astype(np.float64).copy(),
            "size": o.size[e].cpu().numpy().astype(np.float64).copy(), "valid": o.valid[e].cpu().numpy().copy(),
            "lo": env.workspace_lo[e].cpu().numpy().astype(np.float64).copy(),
            "hi": env.workspace_hi[e].cpu().numpy().astype(np.float64).copy(),
        }

    def after_step(self, done: torch.Tensor) -> None:
        """Append the post-step state of each followed env; close the episodes that ended (done (B,))."""
        for e in self._pending():
            if bool(done[e]):
                if e not in self._final:
                    raise EvalError("TrajectoryRecorder: the env reset an episode without calling _record")
                q, tool = self._final.pop(e)
                self._q[e].append(q)
                self._tool[e].append(tool)
                s = self._scene[e]
                self.finished[e] = EpisodeTrajectory(
                    robot_id=self.env.robots[0].pack.id, env_index=e, q=np.stack(self._q[e]),
                    tool=np.stack(self._tool[e]), target=s["target"], obstacle_kind=s["kind"],
                    obstacle_pose=s["pose"], obstacle_size=s["size"], obstacle_valid=s["valid"],
                    workspace_lo=s["lo"], workspace_hi=s["hi"])
            else:
                self._q[e].append(self._q_of(e))
                self._tool[e].append(self._tool_of(e))

    @property
    def complete(self) -> bool:
        """Every followed env has finished its first episode."""
        return not self._pending()
