"""Configuration of the task-space reach environment, one dataclass per recipe table.

Every field here maps one-to-one onto a key of the recipe (`docs/recipes.md`); the defaults
are the defaults of a recipe that leaves the key out. Units are in the field names or stated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tscli.env.terms import default_actions, default_observations, default_rewards, default_terminations

__all__ = ["EnvConfig", "ObstacleConfig", "PhaseConfig", "Sim2RealConfig", "TargetConfig",
           "ToolConfig", "WorkspaceConfig"]


@dataclass
class PhaseConfig:
    """One stage of the coarse → fine action scaling.

    Attributes:
        name: label shown in logs ("coarse", "fine").
        max_translation_m: translation per step at action ±1, per axis (m).
        max_rotation_deg: rotation per step at action ±1, per axis (deg).
        until_step: total env steps (all envs together) at which this phase ends; the last
            phase's value is the training length.
        success_margin: in this phase, training tightens both success tolerances by this
            fraction (0.2: success needs ≤ 0.8 × pos_tolerance_m and ≤ 0.8 × angle_tolerance_deg),
            so that the deterministic policy, which stops where the noisy training policy was
            still rewarded, stops inside the tolerances; evaluation uses the tolerances as written.
            From the start of training a margin slows learning badly: use it in a last phase.
    """

    name: str
    max_translation_m: float
    max_rotation_deg: float
    until_step: int
    success_margin: float = 0.0


@dataclass
class ObstacleConfig:
    """Random obstacles per episode.

    Attributes:
        max_count: obstacle slots per env (K); observations carry K entries, padded.
        min_count: fewest obstacles in a scene.
        kinds: obstacle kinds drawn uniformly: any of "box", "sphere", "cylinder".
        size_min_m, size_max_m: half-extent / radius / half-length range, in units of the
            robot's reach when `scale_by_reach` (default), else metres.
        clearance_m: minimum distance from the start configuration and the target's IK solution.
        scale_by_reach: sizes and placement scale with the robot's reach.
    """

    max_count: int = 3
    min_count: int = 0
    kinds: tuple[str, ...] = ("box", "sphere", "cylinder")
    size_min_m: float = 0.04
    size_max_m: float = 0.10
    clearance_m: float = 0.03
    scale_by_reach: bool = True


@dataclass
class WorkspaceConfig:
    """The box the tool must stay in, centred on the robot base, in units of the robot's reach.

    Attributes:
        half_extent_xy: half size of the box along x and y (× reach).
        z_min_m: bottom of the box (m, above the floor).
        z_max: top of the box (× reach, above the floor).
        floor_z_m: floor height; no moving link may go below it.
    """

    half_extent_xy: float = 1.1
    z_min_m: float = 0.02
    z_max: float = 1.6
    floor_z_m: float = 0.0


@dataclass
class ToolConfig:
    """Tool geometry attached to the tool link: a capsule along the tool z axis."""

    length_m: float = 0.05
    radius_m: float = 0.025


@dataclass
class TargetConfig:
    """How target poses and start configurations are drawn.

    Attributes:
        min_distance: minimum start-to-target tool distance (× reach).
        min_angle_deg: minimum start-to-target orientation difference.
        joint_offset_deg: the target configuration is drawn within ± this of the start's
            joints (180 or more: anywhere in the limits), so target and start share an IK branch.
        wide_fraction: the share of episodes whose target configuration is drawn within
            ± `wide_joint_offset_deg` instead: the large moves of a process (a wrist half-turn, a
            base swing from one table to another). 0: none.
        wide_joint_offset_deg: the joint offset of those episodes.
        start_offset_deg: start configurations are drawn within ± this of the pack's home
            pose (180 or more: anywhere in the limits).
        pool_size: collision-free start configurations pre-sampled per robot.
    """

    min_distance: float = 0.15
    min_angle_deg: float = 10.0
    joint_offset_deg: float = 45.0
    wide_fraction: float = 0.0
    wide_joint_offset_deg: float = 150.0
    start_offset_deg: float = 60.0
    pool_size: int = 2048


@dataclass
class Sim2RealConfig:
    """Sim-to-real options (the paper's future work), all off by default.

    Attributes:
        observation_noise: std of Gaussian noise added to every observation feature.
        action_delay_steps: actions take effect this many steps late.
        limit_joint_velocity: IK steps are clamped to velocity limit × control period.
    """

    observation_noise: float = 0.0
    action_delay_steps: int = 0
    limit_joint_velocity: bool = False


@dataclass
class EnvConfig:
    """The reach environment.

    Attributes:
        num_envs: parallel environments, all robots together.
        robots: robot ids; `robot_weights` splits `num_envs` over them (equal if empty).
        episode_length: steps before time-out.
        pos_tolerance_m, angle_tolerance_deg: success tolerances.
        control_period_s: time per step (used by velocity limits and cycle-time estimates).
        ik_iterations: damped-least-squares iterations per step.
        ik_damping: the damping floor λ_min of those iterations (`tscli.ik.lm`): near a singularity
            a commanded tool motion the arm can make only with a large joint motion is then
            tracked partly, with a small one (the singularity-robust, damped least-squares inverse);
            elsewhere a step then stops a little short of its command (the next step, commanded
            from the pose reached, makes it up).
        ik_tolerance_m, ik_tolerance_deg: a step whose IK misses the commanded pose by more
            than these counts as an IK failure (the command was not reachable).
        reject_infeasible: a step whose IK result is infeasible leaves the robot where it was.
        mode: "kinematic" (robot takes the IK solution) or "dynamic" (PyBullet position control).
        dynamic_substeps: physics steps per env step in dynamic mode.
        verify_with_pybullet: number of envs whose verdicts are cross-checked in PyBullet each step.
        scale_actions_by_reach: translation per step scales with reach / 1 m.
        scene_diagnostics: at each reset, record whether the straight joint-space path from the
            start to the target's IK solution is blocked (`joint_path_blocked` per episode;
            costs a 24-configuration check per reset, so eval turns it on, training leaves it off).
        episode_seeds: each episode's scene (start, target, obstacles) and observation noise are
            drawn from its own key, a function of (seed, robot id, the episode's index) alone, not
            from the one generator stream of all envs; so the scene of episode i is the same
            however long the earlier episodes lasted, in whichever batch it runs. Eval turns it
            on (exactly paired A/B evals, sharded evals); training leaves it off.
        exact_collision: the steps' verdicts (self, obstacle, tool and floor contact) by the
            two-level check: where the capsules report a contact, the flagged pairs are decided on
            the meshes (`tscli.collision.exact`). Eval and simulate turn it on; training leaves
            it off (the capsules alone, conservative). Scene sampling and the observations use
            the capsules either way.
        actions: the action term, one entry: name → parameters (`tscli.env.actions`).
        observations: the observation terms: name → parameters (`tscli.env.observations`).
        rewards: the reward terms: name → parameters with the weight (`tscli.env.rewards`).
        terminations: the termination terms besides success and time-out (`tscli.env.terminations`).
        scenes: the scene generators, name → parameters with the weight (`tscli.env.scenes`);
            empty: every episode gets the random primitives of `obstacles`.
    """

    num_envs: int = 64
    robots: list[str] = field(default_factory=lambda: ["lrmate200id4s", "crx10ia", "gofa5"])
    robot_weights: list[float] = field(default_factory=list)
    episode_length: int = 150
    pos_tolerance_m: float = 0.01
    angle_tolerance_deg: float = 5.0
    control_period_s: float = 0.1
    ik_iterations: int = 3
    ik_damping: float = 1e-6
    ik_tolerance_m: float = 0.005
    ik_tolerance_deg: float = 2.0
    reject_infeasible: bool = True
    mode: str = "kinematic"
    dynamic_substeps: int = 4
    verify_with_pybullet: int = 0
    scale_actions_by_reach: bool = False
    scene_diagnostics: bool = False
    episode_seeds: bool = False
    exact_collision: bool = False
    phases: list[PhaseConfig] = field(default_factory=lambda: [
        PhaseConfig("coarse", 0.3, 80.0, 1_000_000), PhaseConfig("fine", 0.6, 20.0, 2_000_000)])
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)
    targets: TargetConfig = field(default_factory=TargetConfig)
    sim2real: Sim2RealConfig = field(default_factory=Sim2RealConfig)
    actions: dict[str, Any] = field(default_factory=default_actions)
    observations: dict[str, Any] = field(default_factory=default_observations)
    rewards: dict[str, Any] = field(default_factory=default_rewards)
    terminations: dict[str, Any] = field(default_factory=default_terminations)
    scenes: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
