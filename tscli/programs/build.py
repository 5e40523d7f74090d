"""A simulated controller run → a `Program`, and the check of the program's own path.

    program, check = build_program(setup, result, process, "planner", tolerance_m=0.001)

The run's trajectory (the CSV's rows, retimed) is walked segment by segment (each target's last
row, then its dwell row if any):
- a free segment becomes joint moves through `tscli.simulate.waypoints.subsample`'s points, the
  target's row last; via points blend with a zone of `tolerance_m`. A target is an exact stop
  (zone 0) as in the simulation, unless the simulation blended its corner (the segment's
  `zone.applied`, with `zone_m` > 0): then the checked path already rounds the corner, its row
  is a point on that curve and blends like a via point, so the program follows the blend that
  was checked rather than asking the controller for its own;
- a linear segment becomes one linear move to the target (the controller draws the line itself).
The first move goes to the start joints at APPROACH_SPEED_FRACTION of the limits (where the robot
is before the program is unknown).

The program's path — joint interpolation between the points of the free segments, the simulated
rows along the linear ones — is checked again by `tscli.simulate.trajectory.check_path` (the
same checker as the simulation's), from the start on: `check` holds its figures. Zones (corner
blends) are not modelled by that check: a blend leaves the path by up to its radius, as the
controller rounds the corner.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from tscli.json_text import finite_or_none
from tscli.programs.model import JOINT, LINEAR, Program, ProgramMove, ProgramPoint
from tscli.programs.moves import move_between, tcp_rates
from tscli.simulate.waypoints import DEFAULT_TOLERANCE_M, interpolate, subsample
from tscli.simulate.timing import joint_limits
from tscli.simulate.trajectory import check_path

APPROACH_SPEED_FRACTION = 0.1
"""The first move (to the start joints, from wherever the robot is): this share of the limits."""


def segment_ends(result, setup) -> list[tuple[object, int, int, bool, bool]]:
    """(target, first row, target row, has a dwell row, blended) of every segment of a controller
    run, in order; the first row is the previous segment's target row (row 0 for the first);
    blended: the simulation rounded the corner at the target (its `zone` entry says `applied`)."""
    by_name = {t.name: t for t in setup.targets}
    out, cursor = [], 0
    for seg in result.summary["segments"]:
        target = by_name[seg["target"]]
        end = cursor + int(seg["rows"])
        dwell = bool(seg["reached"]) and target.dwell_s > 0
        if end >= len(result.row_targets) or (end > cursor and result.row_targets[end] != target.name):
            raise ValueError(f"segment {target.name!r}: rows {cursor}..{end} do not match the trajectory")
        zone = seg.get("zone")
        out.append((target, cursor, end, dwell, isinstance(zone, dict) and bool(zone.get("applied"))))
        cursor = end + 1 if dwell else end
    return out


def build_program(setup, result, process, controller: str, tolerance_m: float = DEFAULT_TOLERANCE_M
                  ) -> tuple[Program, dict]:
    """The program of one completed controller run and its check (module docstring).

    Args:
        setup: the robot's `RobotSetup`. result: its `ControllerResult`. process: the `Process`
            (the targets' `zone_m` and `speed_mm_s`).
    Returns:
        (program, check): check = {"points", "moves", "deviation_bound_mm", "max_deviation_mm",
        "max_joint_deviation_deg", "collisions", "collision_free", "min_clearance_m"}.
    """
    rows = np.asarray(result.rows, dtype=np.float64)
    times = np.asarray(result.times, dtype=np.float64)
    base_tcp = setup.tcp_poses(torch.as_tensor(rows, dtype=torch.float32)).double().numpy()  # (R, 4, 4)

    positions = base_tcp[:, :3, 3]
    limits = joint_limits(setup.pack)
    rates = tcp_rates(base_tcp, times)
    model_targets = process.targets

    def point(row: int, target: str | None = None) -> ProgramPoint:
        return ProgramPoint(rows[row].copy(), base_tcp[row].copy(), row, target)

    points = [point(0)]
    # the approach: a share of the joint limits; its TCP figures (RAPID writes v100 for it) are nominal
    moves = [ProgramMove(0, JOINT, APPROACH_SPEED_FRACTION, APPROACH_SPEED_FRACTION * float(limits.velocity.max()),
                         APPROACH_SPEED_FRACTION * float(limits.acceleration.max()), 100.0, 1000.0, 90.0)]
    path = [rows[:1]]
    deviations, joint_dev = [0.0], [0.0]
    ends = segment_ends(result, setup)
    for i, (target, a, b, dwell, blended) in enumerate(ends):
        if b == a:
            continue  # no motion (a target reached where the last ended)
        spec = model_targets[target.index]
        zone = tolerance_m if blended and not dwell and i < len(ends) - 1 else 0.0
        dwell_s = target.dwell_s if dwell else 0.0
        if target.motion == "linear":
            points.append(point(b, target.name))
            moves.append(move_between(a, b, len(points) - 1, LINEAR, result.velocities, result.accelerations, times,
                                      rates, limits.velocity, limits.acceleration, zone, dwell_s,
                                      getattr(spec, "speed_mm_s", None)))
            path.append(rows[a + 1:b + 1])
            continue
        keep = [a + k for k in subsample(rows[a:b + 1], setup.tcp_positions, tolerance_m, positions[a:b + 1])]
        for j, (k0, k1) in enumerate(zip(keep[:-1], keep[1:])):
            last = j == len(keep) - 2
            points.append(point(k1, target.name if last else None))
            moves.append(move_between(k0, k1, len(points) - 1, JOINT, result.velocities, result.accelerations,
                                      times, rates, limits.velocity, limits.acceleration,
                                      zone if last else tolerance_m, dwell_s if last else 0.0))
            if k1 - k0 >= 2:
                line = interpolate(rows, k0, k1)
                deviations.append(float(np.linalg.norm(setup.tcp_positions(line) - positions[k0 + 1:k1], axis=1).max()))
                joint_dev.append(math.degrees(float(np.abs(line - rows[k0 + 1:k1]).max())))
        path.append(rows[keep[1:]])
    program_path = np.concatenate(path)
    check = check_path(setup, torch.as_tensor(program_path, dtype=torch.float32))
    collisions = int(check.collides.sum())
    clearance = float(check.clearance.min()) if check.clearance.numel() else math.inf
    pack = setup.pack
    tcp_flange = setup.tcp.double().numpy()
    program = Program(name=f"{pack.id}_{controller}", robot=pack.id, vendor=pack.vendor, model=pack.model,
                      controller=controller, joint_names=tuple(pack.joint_names),
                      j23_factor=getattr(pack, "j23_factor", None), tcp_flange=tcp_flange, points=points, moves=moves)
    program.comments = [f"taskspace simulate: process {process.name}, robot {pack.id} ({pack.model}), "
                        f"controller {controller}",
                        f"{len(points)} points: joint interpolation within {tolerance_m * 1000:g} mm (TCP) of the "
                        f"checked path; re-checked: {collisions} colliding edges",
                        "not run on a vendor controller: check it in the vendor's simulator before use"]
    figures = {"points": len(points), "moves": len(moves), "deviation_bound_mm": tolerance_m * 1000.0,
               "max_deviation_mm": max(deviations) * 1000.0, "max_joint_deviation_deg": max(joint_dev),
               "collisions": collisions, "collision_free": collisions == 0, "min_clearance_m": clearance}
    program.deviation = figures
    return program, finite_or_none(figures)
