"""`taskspace bench motion DIR`: MotionBenchMaker-style problems (a MoveIt PlanningScene and a
MotionPlanRequest each), run as `simulate` runs them, scored per scenario.

    problems = find_problems(DIR, scenarios=["box"], first=1, last=20)
    doc = run_motion_bench(problems, pack, ["policy", "planner"], policy, recipe, settings)

DIR holds one folder per scenario, each with `sceneNNNN.yaml` + `requestNNNN.yaml` pairs
(MBM's `SCENARIO_ROBOT/` folders). Each problem becomes a simulate process
(`problem_process`): the scene's collision objects as the cell's obstacles, in the URDF root's
frame (the scene's planning frame); the robot placed where its URDF's root puts its base
(`RobotPack.root_to_base`); the floor at the root's z = 0; the request's start joints; one
target, the request's first goal constraint: by joints (`joints_deg`: joint_path and the planner
aim at them, the policy at their TCP pose) or a pose of the pack's tool link; the settings'
tolerances; no tool beyond the pack's own links (a gripper in the URDF is part of the pack).

A problem is **valid** when its start and its joint goal are both free by the two-level verdict
(`RobotSetup.check`, `tscli.simulate.setup.blocked`: self, obstacles, floor, joint limits);
only valid problems are run. Then, as in `simulate` (`tscli.simulate.runner`): every target's IK
solutions, each controller, and one checker for all: a problem is **solved** when the TCP ends
within the tolerances with no colliding step and no joint-limit violation. The policy runs all
valid problems of the run in one batch (`run_policy_rollouts`, one env per problem and
rollout, each with its problem's obstacles, each going through an approach of the goal first
(`--rollout-approach`); `--rollouts K` seeded rollouts per problem, the first the policy's own,
the others with action noise and, with `--rollout-branches`, each aimed at another IK solution
of the goal; a problem's rollout is kept by the
controller's own step verdicts, `tscli.simulate.cell_env.Rollouts`), its wall time per problem
the batch's divided by the problems; joint_path and the planner run per problem (`--workers` / `--address`: as Ray tasks,
`tscli.simulate.sharded.run_controllers_on_ray`).

The document: `{"robot", "tolerance_m", "tolerance_deg", "planner_time_s", "timing", "rollouts",
"rollout_noise", "rollout_branches", "rollout_approach_m", "policy",
"problems": [{"scenario", "index", "start_valid", "goal_valid", "controllers": {NAME: {"solved",
"reason", "position_error_m", "angle_error_deg", "joint_goal_error_rad", "collisions",
"path_length_rad", "cycle_time_s", "wall_time_s"} (the policy's also "rollout": the one kept)}}],
"summary": {SCENARIO: {NAME: {"valid",
"solved", "success_rate", "median_wall_time_s"}}}}`, the summary with an "all" entry over
every scenario. An invalid problem's controllers say `solved: false` and the reason
(`start_invalid`, `goal_invalid`), their figures null.
"""

from __future__ import annotations

import math
import re
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from tscli.errors import TaskspaceError
from tscli.json_text import finite_or_none
from tscli.kinematics.rotations_np import matrix_to_quat
from tscli.robots.pack import RobotPack
from tscli.simulate.model import Process, RobotPlacement, Target, ToolSpec

REQUEST = re.compile(r"^request(\d+)\.yaml$")
START_INVALID = "start_invalid"
GOAL_INVALID = "goal_invalid"
ALL = "all"
"""The summary entry over every scenario."""


class MotionBenchError(TaskspaceError):
    """Bad input to `bench motion` (folder, problem range, scenario names, problem files)."""


@dataclass(frozen=True)
class MotionProblem:
    """One problem: its scenario (the folder's name), its number and its two files."""

    scenario: str
    index: int
    scene: Path
    request: Path

    @property
    def label(self) -> str:
        return f"{self.scenario}/{self.index:04d}"


@dataclass(frozen=True)
class BenchSettings:
    """How problems are judged and planned.

    Attributes:
        tolerance_m, tolerance_deg: how close the TCP must end to the goal pose.
        planner_time_s: RRT-Connect's time budget per try (s).
        seed: seed of the IK restarts and the planner.
        workers, address: Ray (`--workers N` > 1 or `--address`); 1 and None: in this process.
        robot_paths: pack folders the Ray workers search.
        timing: "retimed" (every controller's path retimed under the pack's velocity and
            acceleration limits, then checked, as in `simulate`) or "velocity" (the controller's
            own rows, each edge at the velocity limits).
        rollouts, rollout_noise, rollout_branches, rollout_approach_m: the policy's seeded
            rollouts per problem, in its one batch, the action noise of all but the first,
            whether rollout k aims at the goal's k-th quickest IK solution, and the distance of
            the approach pose it goes through first (0: none) (`tscli.simulate.cell_env.Rollouts`).
    """

    tolerance_m: float = 0.01
    tolerance_deg: float = 5.0
    planner_time_s: float = 2.0
    seed: int = 0
    workers: int = 1
    address: str | None = None
    robot_paths: tuple[str, ...] = ()
    timing: str = "retimed"
    rollouts: int = 1
    rollout_noise: float = 0.3
    rollout_branches: bool = False
    rollout_approach_m: float = 0.3


def parse_range(text: str) -> tuple[int, int]:
    """`A-B` or `A` → (A, B), 1 ≤ A ≤ B; MotionBenchError naming `--problems` otherwise."""
    match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if match is None:
        raise MotionBenchError(f"--problems {text!r}: not a range; fix: write A-B (e.g. 1-90) or one number")
    first = int(match.group(1))
    last = int(match.group(2)) if match.group(2) is not None else first
    if first < 1 or last < first:
        raise MotionBenchError(f"--problems {text}: the range must be 1 <= A <= B; fix: e.g. --problems 1-90")
    return first, last


def find_problems(folder: Path, scenarios: list[str] | None = None, first: int | None = None,
                  last: int | None = None) -> list[MotionProblem]:
    """The problems under `folder` (scenario folders sorted by name, problems by number).

    Args:
        scenarios: folder names to keep, or their names without the robot suffix (`box` for
            `box_ur5` when exactly one folder starts so); None: every one.
        first, last: the problem numbers to keep (inclusive); None: no bound.

    Raises:
        MotionBenchError: the folder is missing, a scenario is unknown, a request has no scene,
            or no problem is left.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise MotionBenchError(f"{folder}: no such folder; fix: give the folder holding the scenario folders "
                               f"(SCENARIO/sceneNNNN.yaml + requestNNNN.yaml), e.g. the unpacked MBM problems/")
    found: dict[str, list[MotionProblem]] = {}
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        items = []
        for request in sorted(sub.iterdir()):
            match = REQUEST.match(request.name)
            if match is None:
                continue
            scene = sub / f"scene{match.group(1)}.yaml"
            if not scene.is_file():
                raise MotionBenchError(f"{request}: no {scene.name} beside it; fix: each requestNNNN.yaml needs "
                                       f"its sceneNNNN.yaml in the same folder")
            items.append(MotionProblem(sub.name, int(match.group(1)), scene, request))
        if items:
            found[sub.name] = sorted(items, key=lambda p: p.index)
    if not found:
        raise MotionBenchError(f"{folder}: no problems (SCENARIO/sceneNNNN.yaml + requestNNNN.yaml) in its "
                               f"folders; fix: give the folder that holds the scenario folders")
    names = list(found)
    if scenarios is not None:
        chosen = []
        for name in scenarios:
            matches = [name] if name in found else [n for n in names if n.startswith(name + "_")]
            if len(matches) != 1:
                raise MotionBenchError(f"--scenarios: {name!r} is {'ambiguous' if matches else 'not a scenario'} "
                                       f"in {folder}; fix: one or more of {', '.join(names)} (comma-separated)")
            chosen.append(matches[0])
        names = list(dict.fromkeys(chosen))
    problems = [p for n in names for p in found[n]
                if (first is None or p.index >= first) and (last is None or p.index <= last)]
    if not problems:
        shown = f" numbered {first}-{last}" if first is not None else ""
        raise MotionBenchError(f"{folder}: no problems{shown} in {', '.join(names)}; fix: a --problems range "
                               f"the folders have")
    return problems


def problem_process(problem: MotionProblem, pack: RobotPack, tolerance_m: float, tolerance_deg: float
                    ) -> tuple[Process, RobotPlacement]:
    """The simulate process of one problem and where the robot stands (the module docstring).

    Raises MotionBenchError (one line naming the file and the key) for a file that cannot be
    read, an allowed-collision entry between an object and the robot, a goal the robot cannot
    be given, or a start or goal without a value for each of the pack's joints.
    """
    from tscli.simulate.moveit_scene import SceneError
    from tscli.simulate.moveit_yaml import read_motion_request, read_planning_scene

    try:
        scene = read_planning_scene(problem.scene)
        request = read_motion_request(problem.request)
        if scene.allowed:
            obj, links = next(iter(scene.allowed.items()))
            raise SceneError(str(problem.scene), 0, f"allowed_collision_matrix: lets object {obj!r} touch "
                             f"{', '.join(links)}", "the bench checks every obstacle against every robot link; set "
                             "those entries to false")
        if not request.goals:
            raise SceneError(str(problem.request), 0, "goal_constraints: none given", "give one goal constraint")
        start = request.ordered(request.start_joints, pack.joint_names)
        goal = request.goals[0]
        if goal.joints is not None:
            joints = request.ordered(goal.joints, pack.joint_names, "goal_constraints[0]")
            target = Target("goal", None, None, tolerance_m, tolerance_deg,
                            joints_deg=tuple(math.degrees(v) for v in joints))
        else:
            pose = goal.pose
            if pose.link != pack.tool_link or any(pose.offset_m):
                raise SceneError(str(problem.request), 0, f"goal_constraints[0]: a pose of link {pose.link!r}"
                                 + (" with a target_point_offset" if any(pose.offset_m) else ""),
                                 f"give a pose of the pack's tool link {pack.tool_link!r} (no offset), or joints")
            target = Target("goal", pose.position_m, pose.quat_xyzw, tolerance_m, tolerance_deg)
    except SceneError as exc:
        raise MotionBenchError(str(exc)) from None
    base = pack.root_to_base()
    placement = RobotPlacement(pack.id, tuple(float(v) for v in base[:3, 3]),
                               tuple(float(v) for v in matrix_to_quat(base[:3, :3])),
                               tuple(math.degrees(v) for v in start))
    process = Process(name=problem.label, source=problem.request, floor_z_m=0.0, obstacles=tuple(scene.entries),
                      robots=(placement,), targets=(target,), tool=ToolSpec(capsules=()))
    return process, placement


def joint_path_length(rows: np.ndarray) -> float:
    """Length (rad) of the joint path through rows (R, n): the sum of the steps' Euclidean norms."""
    return float(np.linalg.norm(np.diff(rows, axis=0), axis=1).sum()) if rows.shape[0] > 1 else 0.0


ProgressCallback = Callable[[MotionProblem, str], None]
"""Called as (problem, stage): "setup" once its setup and validity are known, then each
controller's name as its run is done (at once for an invalid problem)."""


def html_name(problem: MotionProblem) -> str:
    """The replay file of one problem: SCENARIO-NNNN.html."""
    return f"{problem.scenario}-{problem.index:04d}.html"


def check_html_folder(folder: Path, problems: list[MotionProblem], force: bool) -> None:
    """OutputPathError (one line) unless the replays of `problems` may be written into `folder`:
    a folder that can be written, and no replay there already unless `force`."""
    from tscli.output_paths import OutputPathError, check_writable_folder

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputPathError(f"--html {folder}: a file, not a folder; fix: name a folder for the replays")
    check_writable_folder(folder, f"--html {folder}")
    if not force:
        taken = [folder / html_name(p) for p in problems if (folder / html_name(p)).exists()]
        if taken:
            raise OutputPathError(f"{taken[0]} exists; fix: pass --force to overwrite it, or --html another folder")


def run_motion_bench(problems: list[MotionProblem], pack: RobotPack, controllers: list[str], policy, recipe,
                     settings: BenchSettings, on_progress: ProgressCallback | None = None,
                     html_dir: Path | None = None) -> dict:
    """Run `controllers` on every problem (the module docstring); the JSON document.

    Args:
        policy, recipe: the `LoadedPolicy` and its `Recipe` (the recipe's env also sets the
            control period and IK settings of every controller, as in `simulate`).
        html_dir: where to write each problem's 3-D replay (`html_name`) after it ran, every
            controller in one file (`tscli.replay.simulation`); None: none.
    """
    from tscli.simulate.cell_env import Rollouts
    from tscli.simulate.planner import PlannerConfig
    from tscli.simulate.runner import run_controller, solve_targets
    from tscli.simulate.setup import blocked, build_setups

    runtimes: dict = {}
    entries, valid = [], []
    for problem in problems:
        process, placement = problem_process(problem, pack, settings.tolerance_m, settings.tolerance_deg)
        (setup,) = build_setups(process, [pack], [placement], recipe.env, runtimes=runtimes)
        bad = blocked(setup.check(torch.stack([setup.start_q, setup.targets[0].joint_goal
                                               if setup.targets[0].joint_goal is not None else setup.start_q])))
        entry = {"scenario": problem.scenario, "index": problem.index, "start_valid": not bool(bad[0]),
                 "goal_valid": not bool(bad[1]), "controllers": {}}
        if setup.targets[0].joint_goal is None:
            entry["goal_valid"] = None  # a pose goal: decided by its IK (the controllers' reason)
        entries.append(entry)
        if on_progress:
            on_progress(problem, "setup")
        if entry["start_valid"] and entry["goal_valid"] is not False:
            valid.append((problem, process, placement, setup, entry))
            continue
        reason = START_INVALID if not entry["start_valid"] else GOAL_INVALID
        for name in controllers:
            entry["controllers"][name] = _skipped(reason)
            if on_progress:
                on_progress(problem, name)
    planner_cfg = PlannerConfig(time_budget_s=settings.planner_time_s, seed=settings.seed)
    rollouts = Rollouts(settings.rollouts, settings.rollout_noise, settings.rollout_branches,
                        settings.rollout_approach_m)
    if valid:
        labels = [problem.label for problem, *_ in valid]
        robots = solve_targets([v[3] for v in valid], labels, settings.seed)
        by_label = {problem.label: problem for problem, *_ in valid}

        def progress(label: str, name: str) -> None:
            if on_progress:
                on_progress(by_label[label], name)

        if settings.workers > 1 or settings.address:
            from tscli.simulate.sharded import run_controllers_on_ray
            run_controllers_on_ray([v[1] for v in valid], [v[2] for v in valid], robots, controllers, policy,
                                   recipe, planner_cfg, settings.seed, settings.workers, settings.address,
                                   settings.robot_paths, progress, settings.timing, rollouts)
        else:
            for name in controllers:
                run_controller(name, robots, policy, recipe, planner_cfg, settings.seed, progress, settings.timing,
                               rollouts)
        for (problem, _, _, _, entry), label in zip(valid, labels):
            for name in controllers:
                entry["controllers"][name] = _entry(robots[label].controllers[name], name)
        if html_dir is not None:
            _write_replays(Path(html_dir), valid, labels, robots)
    return finite_or_none({
        "robot": pack.id, "tolerance_m": settings.tolerance_m, "tolerance_deg": settings.tolerance_deg,
        "planner_time_s": settings.planner_time_s, "timing": settings.timing,
        "rollouts": settings.rollouts, "rollout_noise": settings.rollout_noise,
        "rollout_branches": settings.rollout_branches, "rollout_approach_m": settings.rollout_approach_m,
        "policy": str(policy.source) if policy is not None else None,
        "problems": entries, "summary": summarise(entries, controllers)})


def _write_replays(folder: Path, valid: list, labels: list[str], robots: dict) -> None:
    """One replay per problem that ran (its robot under its pack id, every controller)."""
    from tscli.replay.simulation import simulation_replay
    from tscli.simulate.runner import SimulationResult
    from tscli.train.run_folder import atomic_write_text

    folder.mkdir(parents=True, exist_ok=True)
    for (problem, process, _, _, _), label in zip(valid, labels):
        result = SimulationResult(process, {robots[label].setup.pack.id: robots[label]})
        atomic_write_text(folder / html_name(problem), simulation_replay(result))


def _skipped(reason: str) -> dict:
    return {"solved": False, "reason": reason, "position_error_m": None, "angle_error_deg": None,
            "joint_goal_error_rad": None, "collisions": None, "path_length_rad": None, "cycle_time_s": None,
            "wall_time_s": None}


def _entry(result, name: str) -> dict:
    """One controller's figures on one problem from its `ControllerResult` (one segment)."""
    summary = result.summary
    (segment,) = summary["segments"]
    wall = summary["wall_time_s"]
    if name == "policy":
        wall = wall / summary["batched_with"]
    return {"solved": bool(summary["completed"]), "reason": segment["reason"],
            "position_error_m": segment["position_error_m"], "angle_error_deg": segment["angle_error_deg"],
            "joint_goal_error_rad": segment["joint_goal_error_rad"], "collisions": summary["collisions"],
            "path_length_rad": joint_path_length(result.rows), "cycle_time_s": summary["cycle_time_s"],
            "wall_time_s": wall, **({"rollout": summary["rollout"]} if name == "policy" else {})}


def summarise(entries: list[dict], controllers: list[str]) -> dict:
    """Per scenario (and ALL) and controller: valid problems, solved ones, the rate, the median wall
    time per valid problem."""
    groups: dict[str, list[dict]] = {}
    for entry in entries:
        groups.setdefault(entry["scenario"], []).append(entry)
    groups[ALL] = list(entries)
    out = {}
    for scenario, items in groups.items():
        runs = [e for e in items if e["start_valid"] and e["goal_valid"] is not False]
        out[scenario] = {}
        for name in controllers:
            solved = sum(bool(e["controllers"][name]["solved"]) for e in runs)
            walls = [e["controllers"][name]["wall_time_s"] for e in runs]
            out[scenario][name] = {"valid": len(runs), "solved": solved,
                                   "success_rate": solved / len(runs) if runs else None,
                                   "median_wall_time_s": statistics.median(walls) if walls else None}
    return out

