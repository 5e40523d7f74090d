"""One robot standing in one cell: everything a controller needs, in the robot's base frame.

    setup = robot_setup(process, pack, placement, env_cfg)
    setup.tcp_poses(q)            # (B, n) → (B, 4, 4) TCP poses in the base frame
    setup.check(q)                # feasibility against the cell (floor, obstacles, tool, self)
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import torch

from tscli.collision.obstacles import Obstacles
from tscli.collision.tool import ToolGeometry
from tscli.collision.report import FeasibilityReport
from tscli.env.config import EnvConfig
from tscli.env.robot_runtime import RobotRuntime, workspace_box
from tscli.errors import TaskspaceError
from tscli.kinematics.rotations_np import quat_to_matrix
from tscli.robots.pack import RobotPack


class SimulationError(TaskspaceError):
    """A process cannot be simulated as given (robot, start joints, policy)."""


@dataclass
class SimTarget:
    """One target of the process, for one robot.

    Attributes:
        name: the target's name. index: its position in the process.
        tcp_world: (4, 4) the TCP pose asked for, in the cell frame.
        tcp_base: (4, 4) float32 the same pose in the robot's base frame.
        tool_base: (4, 4) float32 the tool-link pose that puts the TCP there (base frame).
        tolerance_m, tolerance_rad: how close the TCP must get.
        dwell_s: time spent at the target once reached. motion: "free" or "linear".
        joint_goal: (n,) float32 the target's joints (rad) for a target given by `joints_deg`
            (the pose above is their FK), else None.
        zone_m: the blend radius through the target (0: an exact stop).
        speed_mm_s: a linear target's TCP speed (None: as fast as the joint limits allow).
    """

    name: str
    index: int
    tcp_world: np.ndarray
    tcp_base: torch.Tensor
    tool_base: torch.Tensor
    tolerance_m: float
    tolerance_rad: float
    dwell_s: float
    motion: str
    joint_goal: torch.Tensor | None = None
    zone_m: float = 0.0
    speed_mm_s: float | None = None


@dataclass
class RobotSetup:
    """A robot placed in a cell.

    Attributes:
        pack: the robot pack. robot: its runtime with the cell's floor and tool.
        base_pose: (4, 4) float64 cell ← base. tcp: (4, 4) float32 tool link ← TCP.
        obstacles: (1, K) the cell's obstacles in the base frame. obstacle_names: (K,) their names.
        start_q: (n,) float32 start joints. targets: the process's targets.
        control_period_s: the time of one control step (the env's).
    """

    pack: RobotPack
    robot: RobotRuntime
    base_pose: np.ndarray
    tcp: torch.Tensor
    obstacles: Obstacles
    obstacle_names: list[str]
    start_q: torch.Tensor
    targets: list[SimTarget]
    control_period_s: float

    @property
    def dof(self) -> int:
        return self.robot.kinematics.dof

    @property
    def velocity(self) -> torch.Tensor:
        """(n,) joint velocity limits."""
        return self.robot.kinematics.velocity

    def tcp_poses(self, q: torch.Tensor) -> torch.Tensor:
        """(B, n) joints → (B, 4, 4) TCP poses in the base frame."""
        return self.robot.kinematics.fk(q.to(torch.float32)) @ self.tcp

    def tcp_positions(self, q: np.ndarray) -> np.ndarray:
        """(B, n) joints (numpy) → (B, 3) float64 TCP positions in the base frame (the
        `tscli.simulate.waypoints` TcpFn)."""
        return self.tcp_poses(torch.as_tensor(q, dtype=torch.float32)).double().numpy()[:, :3, 3]

    def to_world(self, poses: torch.Tensor) -> np.ndarray:
        """(B, 4, 4) base-frame poses → (B, 4, 4) float64 cell-frame poses."""
        return self.base_pose[None] @ poses.double().numpy()

    def check(self, q: torch.Tensor) -> FeasibilityReport:
        """Feasibility of configurations q (B, n) in the cell: the two-level verdict (contacts the
        capsules report decided on the meshes, `tscli.collision.exact`); the distances are the
        capsules' (lower bounds)."""
        q = q.to(torch.float32)
        return self.robot.check(q, self.obstacles.expand(q.shape[0]), exact=True)[0]


def blocked(report: FeasibilityReport) -> torch.Tensor:
    """(B,) bool: a configuration the process may not pass through: self, obstacle or tool
    collision, below the floor, outside the joint limits (the workspace box is not a rule here)."""
    return (report.self_collision | report.obstacle_collision | report.tool_collision | report.floor_violation
            | report.joint_limit_violation)


def start_problem(setup: RobotSetup) -> str | None:
    """What makes the start joints a pose the process cannot leave (see `blocked`): the obstacles it
    overlaps, by name, with the depth; a self or tool collision; the floor. None when it is free."""
    report = setup.check(setup.start_q[None])
    if not bool(blocked(report)[0]):
        return None
    margin = setup.robot.collision.config.margin
    problems = []
    clearance = report.obstacle_clearance
    if clearance is not None and clearance.shape[1]:
        hits = [(float(d), name) for name, d in zip(setup.obstacle_names, clearance[0].tolist()) if d < margin]
        problems += [f"collides with '{name}' ({-d * 1000:.0f} mm deep)" if d < 0 else
                     f"is {d * 1000:.0f} mm from '{name}' (under the {margin * 1000:g} mm margin)"
                     for d, name in sorted(hits)]
    if bool(report.self_collision[0]):
        problems.append("collides with itself")
    if bool(report.tool_collision[0]) and not problems:
        problems.append("has the tool in collision with the arm")
    if bool(report.floor_violation[0]):
        problems.append(f"reaches {-float(report.min_floor_distance[0]) * 1000:.0f} mm below the floor")
    if bool(report.joint_limit_violation[0]):
        problems.append("is outside the joint limits")
    return ", ".join(problems) or "is blocked"


def check_starts(process, setups: list[RobotSetup], robot_placements: list) -> None:
    """SimulationError naming the robot, what its start pose collides with and the fix, for the
    first setup whose start joints are blocked: no controller could leave them, so nothing the
    simulation measured there would mean anything."""
    in_file = {id(p): i for i, p in enumerate(process.robots)}
    for setup, placement in zip(setups, robot_placements):
        problem = start_problem(setup)
        if problem is None:
            continue
        start = "its start_joints_deg" if placement.start_joints_deg else "the pack's home"
        if id(placement) in in_file:
            where = f"{process.source}: robots[{in_file[id(placement)]}] ({setup.pack.id})"
            moves = f"robots[{in_file[id(placement)]}].base_position_m"
        else:
            where = f"{process.source}: robot {setup.pack.id} (at the origin)"
            moves = "the robot (a [[robots]] entry with base_position_m)"
        raise SimulationError(f"{where}: the start pose ({start}) {problem}; fix: move the obstacle or {moves}, "
                              f"or give start_joints_deg clear of it")


def robot_runtime(pack: RobotPack, env_cfg: EnvConfig, floor_z_m: float, tool=None) -> RobotRuntime:
    """The robot's runtime for one env in a cell: the floor check at the cell's floor (base frame),
    the cell's tool geometry, and no workspace check.

    A cell's rules are its own (obstacles, floor, self, joint limits: `blocked`); the recipe's
    workspace box is a training rule, so the env's steps, the probes and the runtime layers do
    not refuse a pose outside it. The box itself stays the recipe's, in the base frame as in
    training (its bottom on the recipe's floor, not the cell's), for the policy's observations.
    """
    cfg = copy.deepcopy(env_cfg)
    cfg.workspace.floor_z_m = float(floor_z_m)  # the floor check (and the links it covers) at the cell's floor
    runtime = RobotRuntime.build(pack, slice(0, 1), cfg, tool=tool)
    lo, hi = workspace_box(env_cfg.workspace, runtime.reach)
    return dataclasses.replace(
        runtime, workspace_lo=torch.tensor(lo), workspace_hi=torch.tensor(hi),
        collision=_without_workspace(runtime.collision), scene_collision=_without_workspace(runtime.scene_collision))


def _without_workspace(model):
    return dataclasses.replace(model, config=dataclasses.replace(model.config, workspace_lo=None, workspace_hi=None))


LIMIT_SLACK_RAD = 1e-6
"""Joints given in degrees this far outside a limit are taken as at the limit (rounding)."""


def joints_in_limits(pack: RobotPack, degrees: tuple[float, ...], where: str, key: str, fix_missing: str
                     ) -> torch.Tensor:
    """(n,) float32 joints (rad) of `degrees` (the value of `key`), clamped onto the limits where
    they are off by rounding only; SimulationError on a wrong count or a joint outside the limits."""
    if len(degrees) != pack.dof:
        raise SimulationError(f"{where}: {key} has {len(degrees)} values, robot {pack.id} has "
                              f"{pack.dof} joints ({', '.join(pack.joint_names)}); fix: give {pack.dof} angles "
                              f"in degrees{fix_missing}")
    q = [math.radians(d) for d in degrees]
    for name, value, lo, hi in zip(pack.joint_names, q, pack.lower, pack.upper):
        if not lo - LIMIT_SLACK_RAD <= value <= hi + LIMIT_SLACK_RAD:
            raise SimulationError(f"{where}: {key}: joint {name} = {math.degrees(value):.2f}° is outside "
                                  f"[{math.degrees(lo):.1f}°, {math.degrees(hi):.1f}°]; fix: a value inside the limits")
    clamped = [min(max(v, lo), hi) for v, lo, hi in zip(q, pack.lower, pack.upper)]
    return torch.tensor(clamped, dtype=torch.float32)


def start_joints(pack: RobotPack, degrees: tuple[float, ...] | None, where: str) -> torch.Tensor:
    """(n,) the start joints: `start_joints_deg` or the pack's home; SimulationError on a wrong
    count or joints outside the limits."""
    if degrees is None or len(degrees) == 0:
        return torch.tensor(pack.home, dtype=torch.float32)
    return joints_in_limits(pack, degrees, where, "start_joints_deg", " or leave it out (the pack's home)")


def make_targets(targets, base_pose: np.ndarray, tcp: np.ndarray, pack: RobotPack | None = None,
                 kinematics=None, where: str = "") -> list[SimTarget]:
    """The process targets (position_m, quat_xyzw, tolerances, ...) in a robot's base frame; a
    target given by `joints_deg` posed by the robot's FK (`kinematics`, the chain of `pack`;
    SimulationError naming `where` and the target when its joints do not fit the robot)."""
    base_inv = np.linalg.inv(base_pose)
    tcp_inv = np.linalg.inv(tcp)
    out = []
    for i, t in enumerate(targets):
        joint_goal = None
        if t.joints_deg is not None:
            if pack is None or kinematics is None:
                raise ValueError("a target by joints needs the robot's pack and kinematics")
            joint_goal = joints_in_limits(pack, t.joints_deg, where, f"targets[{i}].joints_deg ({t.name})", "")
            tool = kinematics.fk(joint_goal[None])[0].double().numpy()
            world = base_pose @ tool @ tcp
        else:
            world = np.eye(4)
            world[:3, :3] = quat_to_matrix(t.quat_xyzw)
            world[:3, 3] = t.position_m
        in_base = base_inv @ world
        out.append(SimTarget(t.name, i, world, torch.tensor(in_base, dtype=torch.float32),
                             torch.tensor(in_base @ tcp_inv, dtype=torch.float32), float(t.tolerance_m),
                             math.radians(float(t.tolerance_deg)), float(t.dwell_s), t.motion, joint_goal,
                             float(t.zone_m), t.speed_mm_s))
    return out


def placements(process, robot_option: str | None, registry_ids: list[str]) -> list:
    """The robots to simulate and where they stand: `--robot ID,ID|all` (placed where the file's
    [[robots]] puts them, else at the origin), or the file's [[robots]], or every registered
    robot at the origin; RegistryError if `--robot` names no robot."""
    from tscli.robots.registry import robot_ids
    from tscli.simulate.model import RobotPlacement

    listed = {r.id: r for r in process.robots}
    if robot_option is None:
        if process.robots:
            return list(process.robots)
        ids = registry_ids
    else:
        ids = robot_ids(robot_option, registry_ids)
    return [listed.get(rid, RobotPlacement(id=rid)) for rid in ids]


def placement_packs(process, robot_placements: list, registry, robot_option: str | None) -> list[RobotPack]:
    """The pack of each placement (`placements`' result); SimulationError for an unknown id, naming
    where it was given: the process file's `robots[i].id`, or `--robot`."""
    from tscli.errors import RegistryError

    in_file = {id(p): i for i, p in enumerate(process.robots)}
    packs = []
    for placement in robot_placements:
        try:
            packs.append(registry.get(placement.id))
        except RegistryError as exc:
            if robot_option is None and id(placement) in in_file:
                where = f"{process.source}: robots[{in_file[id(placement)]}].id"
            else:
                where = f"--robot {robot_option}"
            raise SimulationError(f"{where}: {exc}; fix: one of the known ids, or --robot-path to the folder of "
                                  f"its pack") from None
    return packs


def build_setups(process, packs: list[RobotPack], robot_placements: list, env_cfg: EnvConfig,
                 base_poses: list[np.ndarray] | None = None, runtimes: dict | None = None) -> list[RobotSetup]:
    """One `RobotSetup` per placement (packs in the same order).

    Args:
        env_cfg: the policy recipe's env config (tool default, IK tolerances, control period).
        base_poses: (4, 4) cell ← base per placement instead of the placements' own (`--place`).
        runtimes: a cache of robot runtimes to use and fill, shared by calls for processes with
            the same tool geometry (`bench motion`); None: one for this call.
    """
    from tscli.simulate.cell import base_pose, cell_primitives, floor_in_base, obstacles_in_base
    from tscli.simulate.tool import tcp_offset, tool_geometry

    primitives = cell_primitives(process)
    tcp = tcp_offset(process.tool)
    tool = tool_geometry(process.tool, ToolGeometry.default(env_cfg.tool.length_m, env_cfg.tool.radius_m))
    robots: dict[tuple[str, float], RobotRuntime] = {} if runtimes is None else runtimes  # per robot and floor
    out = []
    for i, (pack, placement) in enumerate(zip(packs, robot_placements)):
        where = f"{process.source}: robots[{i}] ({pack.id})"
        pose = base_poses[i] if base_poses is not None else base_pose(placement)
        floor = floor_in_base(process.floor_z_m, pose)
        if (pack.id, floor) not in robots:
            robots[pack.id, floor] = robot_runtime(pack, env_cfg, floor, tool)
        robot = robots[pack.id, floor]
        out.append(RobotSetup(pack, robot, pose, torch.tensor(tcp, dtype=torch.float32),
                              obstacles_in_base(primitives, pose), [p.name for p in primitives],
                              start_joints(pack, placement.start_joints_deg, where),
                              make_targets(process.targets, pose, tcp, pack, robot.kinematics, where),
                              env_cfg.control_period_s))
    return out
