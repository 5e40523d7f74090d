"""Range and consistency checks of a typed Recipe: every problem found, none raised here.

Robot ids are only checked for form (a non-empty list of distinct names); whether a pack
with that id exists is the registry's question at train time.
"""

from __future__ import annotations

import re
from typing import Any

from tscli.env.observations import observed_obstacle_count
from tscli.recipe.schema import ACTIVATIONS, SCHEDULES, Recipe
from tscli.recipe.toml_text import toml_value
from tscli.toml_reader import Problem

OBSTACLE_KINDS = ("box", "sphere", "cylinder")
"""Obstacle shapes the scene can draw."""

MODES = ("kinematic", "dynamic")
"""Env modes: the robot takes the IK solution, or PyBullet position control tracks it."""

SEED_MAX = 2**32 - 1
"""Largest seed: numpy's legacy seeding (which training seeds too) takes 32-bit seeds."""

NUM_ENVS_MAX = 1 << 20
"""Largest env batch a recipe may ask for; the trainer also checks the memory it needs before allocating."""

_NAME = re.compile(r"^[A-Za-z0-9._-]*$")
_DEVICE = re.compile(r"^(cpu|cuda(:\d+)?)$")


def _number(x: float) -> str:
    """A bound as written in messages: integers in full, floats in %g."""
    return str(x) if isinstance(x, int) else f"{x:g}"


class _Checks:
    """Collects problems; each helper checks one key and says how to fix it."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []

    def add(self, key: str, message: str, fix: str, inputs: tuple[str, ...] = ()) -> None:
        """One problem of `key`; `inputs`: the other keys the check read (see `Problem.inputs`)."""
        self.problems.append(Problem(key, message, fix, inputs))

    def above(self, key: str, value: float, low: float, example: Any) -> None:
        if not value > low:
            self.add(key, f"= {toml_value(value)} must be > {low:g}", f"set a value above {low:g}, e.g. {key} = {toml_value(example)}")

    def at_least(self, key: str, value: float, low: float, example: Any) -> None:
        if not value >= low:
            self.add(key, f"= {toml_value(value)} must be >= {low:g}", f"set a value of at least {low:g}, e.g. {key} = {toml_value(example)}")

    def within(self, key: str, value: float, low: float, high: float, example: Any, open_low: bool = False) -> None:
        ok = (value > low if open_low else value >= low) and value <= high
        if not ok:
            bracket = "(" if open_low else "["
            span = f"{bracket}{_number(low)}, {_number(high)}]"
            self.add(key, f"= {toml_value(value)} is outside {span}",
                     f"set a value in {span}, e.g. {key} = {toml_value(example)}")

    def one_of(self, key: str, value: str, choices: tuple[str, ...]) -> None:
        if value not in choices:
            self.add(key, f"= {toml_value(value)} is not one of {', '.join(choices)}",
                     f"set {key} to one of: {', '.join(repr(c) for c in choices)}")

    def subset(self, key: str, values: list[str] | tuple[str, ...], choices: tuple[str, ...]) -> None:
        bad = [v for v in values if v not in choices]
        if bad:
            self.add(key, f"has unknown entries {toml_value(bad)}", f"use only: {', '.join(choices)}")
        if len(set(values)) != len(values):
            self.add(key, f"= {toml_value(list(values))} lists an entry twice", "list each entry once")


def _check_run(c: _Checks, recipe: Recipe) -> None:
    run = recipe.run
    if not _NAME.match(run.name):
        c.add("run.name", f"= {toml_value(run.name)} is not usable in a folder name",
              'use letters, digits, ".", "_" and "-" only, e.g. run.name = "paper-seed1"')
    c.within("run.seed", run.seed, 0, SEED_MAX, 0)
    if not run.output_dir.strip():
        c.add("run.output_dir", "is empty", 'name a folder, e.g. run.output_dir = "runs"')
    if not _DEVICE.match(run.device):
        c.add("run.device", f"= {toml_value(run.device)} is not a torch device this tool supports",
              'use "cpu", "cuda" or "cuda:N"')
    c.at_least("run.torch_threads", run.torch_threads, 0, 1)
    c.at_least("run.log_interval", run.log_interval, 1, 1)


def _check_env(c: _Checks, recipe: Recipe) -> None:
    env = recipe.env
    robots = env.robots
    if not robots:
        c.add("env.robots", "is empty", 'list at least one robot id, e.g. env.robots = ["crx10ia"] (see `taskspace robots`)')
    if any(not r.strip() for r in robots):
        c.add("env.robots", f"= {toml_value(robots)} has an empty id", "remove the empty string")
    if len(set(robots)) != len(robots):
        c.add("env.robots", f"= {toml_value(robots)} lists a robot twice",
              "list each robot once; use env.robot_weights to give one more envs")
    if env.robot_weights:
        if len(env.robot_weights) != len(robots):
            c.add("env.robot_weights", f"has {len(env.robot_weights)} entries for {len(robots)} robots",
                  "give one weight per entry of env.robots, or [] to split envs equally", ("env.robots",))
        if any(not w > 0 for w in env.robot_weights):
            c.add("env.robot_weights", f"= {toml_value(env.robot_weights)} has a weight <= 0",
                  "use positive weights (a robot you do not want goes out of env.robots)")
    c.within("env.num_envs", env.num_envs, 1, NUM_ENVS_MAX, 512)
    if env.num_envs >= 1 and robots and env.num_envs < len(robots):
        c.add("env.num_envs", f"= {env.num_envs} is smaller than the {len(robots)} robots in env.robots",
              f"set env.num_envs >= {len(robots)} so that every robot gets an env", ("env.robots",))
    c.at_least("env.episode_length", env.episode_length, 1, 150)
    c.above("env.pos_tolerance_m", env.pos_tolerance_m, 0, 0.01)
    c.within("env.angle_tolerance_deg", env.angle_tolerance_deg, 0, 180, 5.0, open_low=True)
    c.above("env.control_period_s", env.control_period_s, 0, 0.1)
    c.at_least("env.ik_iterations", env.ik_iterations, 1, 3)
    c.at_least("env.ik_damping", env.ik_damping, 0, 1e-6)
    c.above("env.ik_tolerance_m", env.ik_tolerance_m, 0, 0.005)
    c.within("env.ik_tolerance_deg", env.ik_tolerance_deg, 0, 180, 2.0, open_low=True)
    c.one_of("env.mode", env.mode, MODES)
    c.at_least("env.dynamic_substeps", env.dynamic_substeps, 1, 4)
    c.at_least("env.verify_with_pybullet", env.verify_with_pybullet, 0, 0)
    if env.verify_with_pybullet > env.num_envs >= 1:
        c.add("env.verify_with_pybullet", f"= {env.verify_with_pybullet} is more than env.num_envs = {env.num_envs}",
              f"set it to at most {env.num_envs}", ("env.num_envs",))
    obstacles = env.obstacles
    observed = observed_obstacle_count(env.observations)
    if observed > obstacles.max_count >= 0:
        c.add("observations.nearest_obstacles.count",
              f"= {observed} is more than env.obstacles.max_count = {obstacles.max_count}",
              f"set it to at most {obstacles.max_count}, or raise env.obstacles.max_count",
              ("env.obstacles.max_count",))

    c.at_least("env.obstacles.max_count", obstacles.max_count, 0, 3)
    c.at_least("env.obstacles.min_count", obstacles.min_count, 0, 0)
    if obstacles.min_count > obstacles.max_count >= 0:
        c.add("env.obstacles.min_count", f"= {obstacles.min_count} is more than env.obstacles.max_count = {obstacles.max_count}",
              f"set it to at most {obstacles.max_count}", ("env.obstacles.max_count",))
    c.subset("env.obstacles.kinds", obstacles.kinds, OBSTACLE_KINDS)
    if obstacles.max_count > 0 and not obstacles.kinds:
        c.add("env.obstacles.kinds", "is empty while obstacles are drawn",
              f'list at least one of {", ".join(OBSTACLE_KINDS)}, or set env.obstacles.max_count = 0',
              ("env.obstacles.max_count",))
    c.above("env.obstacles.size_min_m", obstacles.size_min_m, 0, 0.04)
    c.above("env.obstacles.size_max_m", obstacles.size_max_m, 0, 0.10)
    if obstacles.size_min_m > obstacles.size_max_m:
        c.add("env.obstacles.size_min_m", f"= {obstacles.size_min_m:g} is more than env.obstacles.size_max_m = {obstacles.size_max_m:g}",
              "swap them, or make size_min_m <= size_max_m", ("env.obstacles.size_max_m",))
    c.at_least("env.obstacles.clearance_m", obstacles.clearance_m, 0, 0.03)

    c.above("env.workspace.half_extent_xy", env.workspace.half_extent_xy, 0, 1.1)
    c.above("env.workspace.z_max", env.workspace.z_max, 0, 1.6)
    c.at_least("env.tool.length_m", env.tool.length_m, 0, 0.05)
    c.at_least("env.tool.radius_m", env.tool.radius_m, 0, 0.025)
    c.at_least("env.targets.min_distance", env.targets.min_distance, 0, 0.15)
    c.within("env.targets.min_angle_deg", env.targets.min_angle_deg, 0, 180, 10.0)
    c.above("env.targets.joint_offset_deg", env.targets.joint_offset_deg, 0, 45.0)
    c.above("env.targets.start_offset_deg", env.targets.start_offset_deg, 0, 60.0)
    c.within("env.targets.wide_fraction", env.targets.wide_fraction, 0.0, 1.0, 0.3)
    c.above("env.targets.wide_joint_offset_deg", env.targets.wide_joint_offset_deg, 0, 150.0)
    c.at_least("env.targets.pool_size", env.targets.pool_size, 1, 2048)
    c.at_least("env.sim2real.observation_noise", env.sim2real.observation_noise, 0, 0.0)
    c.at_least("env.sim2real.action_delay_steps", env.sim2real.action_delay_steps, 0, 0)


def _check_phases(c: _Checks, recipe: Recipe) -> None:
    phases = recipe.env.phases
    if not phases:
        c.add("phases", "is empty", "add at least one [[phases]] table with name, max_translation_m, max_rotation_deg, until_step")
        return
    names = [p.name for p in phases]
    previous = 0
    for i, phase in enumerate(phases):
        key = f"phases[{i}]"
        if not phase.name.strip():
            c.add(f"{key}.name", "is empty", 'name the phase, e.g. name = "coarse"')
        elif names.index(phase.name) != i:
            c.add(f"{key}.name", f"= {toml_value(phase.name)} is used by phases[{names.index(phase.name)}] too",
                  "give each phase its own name")
        c.above(f"{key}.max_translation_m", phase.max_translation_m, 0, 0.3)
        c.within(f"{key}.max_rotation_deg", phase.max_rotation_deg, 0, 180, 20.0, open_low=True)
        c.within(f"{key}.success_margin", phase.success_margin, 0, 0.9, 0.2)
        if phase.until_step <= previous:
            what = "must be > 0" if i == 0 else f"must be larger than phases[{i - 1}].until_step = {previous}"
            c.add(f"{key}.until_step", f"= {phase.until_step} {what}",
                  "phases run in file order: make each until_step (the total env step at which "
                  "the phase ends) larger than the one before", (f"phases[{i - 1}].until_step",) if i else ())
        previous = max(previous, phase.until_step)


def _check_ppo(c: _Checks, recipe: Recipe) -> None:
    ppo = recipe.ppo
    c.at_least("ppo.num_steps_per_env", ppo.num_steps_per_env, 1, 24)
    c.at_least("ppo.num_learning_epochs", ppo.num_learning_epochs, 1, 5)
    c.at_least("ppo.num_mini_batches", ppo.num_mini_batches, 1, 4)
    c.above("ppo.learning_rate", ppo.learning_rate, 0, 3e-4)
    if ppo.learning_rate >= 1:
        c.add("ppo.learning_rate", f"= {toml_value(ppo.learning_rate)} is not a usable Adam step size",
              "use a value below 1, typically 1e-4 .. 1e-3")
    c.one_of("ppo.schedule", ppo.schedule, SCHEDULES)
    c.above("ppo.final_learning_rate", ppo.final_learning_rate, 0, 1e-5)
    c.above("ppo.desired_kl", ppo.desired_kl, 0, 0.01)
    c.above("ppo.clip_param", ppo.clip_param, 0, 0.2)
    c.within("ppo.gamma", ppo.gamma, 0, 1, 0.99, open_low=True)
    c.within("ppo.lam", ppo.lam, 0, 1, 0.95)
    c.at_least("ppo.entropy_coef", ppo.entropy_coef, 0, 0.005)
    c.above("ppo.value_loss_coef", ppo.value_loss_coef, 0, 1.0)
    c.above("ppo.max_grad_norm", ppo.max_grad_norm, 0, 1.0)
    for key in ("actor_hidden_dims", "critic_hidden_dims"):
        dims = getattr(ppo, key)
        if not dims or any(d < 1 for d in dims):
            c.add(f"ppo.{key}", f"= {toml_value(dims)} needs at least one layer, each of width >= 1",
                  f"e.g. ppo.{key} = [256, 256]")
    c.one_of("ppo.activation", ppo.activation, ACTIVATIONS)
    c.above("ppo.init_noise_std", ppo.init_noise_std, 0, 1.0)
    c.above("ppo.init_noise_std_rotation_scale", ppo.init_noise_std_rotation_scale, 0, 1.0)
    c.at_least("ppo.save_interval", ppo.save_interval, 1, 50)

    if recipe.env.num_envs >= 1 and ppo.num_steps_per_env >= 1 and ppo.num_mini_batches >= 1:
        samples = recipe.steps_per_iteration
        if samples % ppo.num_mini_batches:
            divisors = [d for d in range(1, min(samples, 4 * ppo.num_mini_batches) + 1) if samples % d == 0]
            near = min(divisors, key=lambda d: abs(d - ppo.num_mini_batches))
            c.add("ppo.num_mini_batches",
                  f"= {ppo.num_mini_batches} does not divide env.num_envs × ppo.num_steps_per_env = {samples}",
                  f"use a divisor of {samples} (nearest: {near}), or change ppo.num_steps_per_env",
                  ("env.num_envs", "ppo.num_steps_per_env"))
        if recipe.env.phases and recipe.total_steps > 0 and recipe.total_steps < samples:
            c.add(f"phases[{len(recipe.env.phases) - 1}].until_step",
                  f"= {recipe.total_steps} is less than one PPO iteration ({samples} samples)",
                  "raise the last until_step, or lower env.num_envs or ppo.num_steps_per_env",
                  ("env.num_envs", "ppo.num_steps_per_env"))


def _check_eval(c: _Checks, recipe: Recipe) -> None:
    ev, env = recipe.eval, recipe.env
    c.at_least("eval.stall_handover_steps", ev.stall_handover_steps, 1, 20)
    c.at_least("eval.stall_handover_branches", ev.stall_handover_branches, 0, 8)
    if ev.stall_handover and "joint_path_residual" not in env.actions:
        c.add("eval.stall_handover", f"= true hands a stalled episode over to the joint-path base step, and the "
              f"action term is {', '.join(env.actions)}",
              "use [actions.joint_path_residual], or eval.stall_handover = false", ("actions",))
    if ev.safety_filter and not ({"direction_probes", "action_probes"} & set(env.observations)):
        c.add("eval.safety_filter", "= true needs probe steps to fall back on, and no probes are observed",
              "add [observations.direction_probes] or [observations.action_probes], or eval.safety_filter = false",
              ("observations",))


def _check_rewards(c: _Checks, recipe: Recipe) -> None:
    env = recipe.env
    if "residual_on_clear_line" in env.rewards and "base_path_clear" not in env.observations:
        c.add("rewards.residual_on_clear_line", "reads the base_path_clear observation, which is not observed",
              "add [observations.base_path_clear], or leave the term out", ("observations",))


def check_recipe(recipe: Recipe) -> list[Problem]:
    """Every range and consistency problem of a typed recipe, table by table."""
    c = _Checks()
    _check_run(c, recipe)
    _check_env(c, recipe)
    _check_phases(c, recipe)
    _check_ppo(c, recipe)
    _check_eval(c, recipe)
    _check_rewards(c, recipe)
    return c.problems
