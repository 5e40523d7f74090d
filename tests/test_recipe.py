"""Recipes: schema, loading, validation messages, --set overrides, rsl-rl mapping, train --dry-run."""

from __future__ import annotations

import io
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from conftest import run_main
from tscli.errors import RecipeError, TaskspaceError
from tscli.recipe import dump_recipe, load_recipe, recipe_from_dict, recipe_to_dict, to_rsl_rl_config
from tscli.recipe.layout import all_keys

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"


def write(tmp_path: Path, text: str, name: str = "r.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def problems_of(path: Path, overrides: list[str] = ()) -> list[str]:
    with pytest.raises(RecipeError) as info:
        load_recipe(path, overrides)
    return info.value.problems


def one_problem(path: Path, overrides: list[str] = ()) -> str:
    problems = problems_of(path, overrides)
    assert len(problems) == 1, problems
    return problems[0]


# ---------------------------------------------------------------- shipped recipes

@pytest.mark.parametrize("name", ["paper", "paper-faithful", "quickstart", "transfer", "best", "cells", "process", "motion"])
def test_shipped_recipes_validate(name):
    recipe = load_recipe(RECIPES / f"{name}.toml")
    assert recipe.run.name == name
    assert recipe.env.seed == recipe.run.seed
    assert recipe.steps_per_iteration % recipe.ppo.num_mini_batches == 0


def test_paper_recipe_encodes_table_2():
    r = load_recipe(RECIPES / "paper.toml")
    assert r.ppo.learning_rate == 3e-4
    assert (r.ppo.gamma, r.ppo.lam, r.ppo.clip_param) == (0.99, 0.95, 0.2)
    assert r.ppo.actor_hidden_dims == [256, 256] and r.ppo.critic_hidden_dims == [256, 256]
    assert r.env.num_envs == 25
    assert r.total_steps == 2_000_000
    # buffer 40 960 → 25 × 1640 = 41 000; batch 2048 → 20 mini-batches of 2050 (both within 0.2 %)
    assert r.steps_per_iteration == 41_000 and abs(r.steps_per_iteration / 40_960 - 1) < 2e-3
    assert r.ppo.num_mini_batches == 20 and r.mini_batch_size == 2050
    assert r.env.episode_length == 256  # = time horizon
    assert [(p.name, p.max_translation_m, p.max_rotation_deg) for p in r.env.phases] == [
        ("coarse", 0.3, 80.0), ("fine", 0.6, 20.0)]
    assert r.env.robots == ["lrmate200id4s", "crx10ia", "gofa5"]


def test_paper_faithful_recipe_keeps_table_2_and_the_papers_action():
    paper, faithful = load_recipe(RECIPES / "paper.toml"), load_recipe(RECIPES / "paper-faithful.toml")
    table_2 = ("learning_rate", "gamma", "lam", "clip_param", "actor_hidden_dims", "critic_hidden_dims",
               "num_steps_per_env", "num_mini_batches")
    assert {k: getattr(faithful.ppo, k) for k in table_2} == {k: getattr(paper.ppo, k) for k in table_2}
    assert (faithful.env.num_envs, faithful.total_steps, faithful.env.robots) == (
        paper.env.num_envs, paper.total_steps, paper.env.robots)
    assert list(faithful.env.actions) == ["task_space_delta"]  # no joint-path base
    assert not faithful.eval.safety_filter and not faithful.eval.stall_handover  # the policy alone
    assert [(p.name, p.max_rotation_deg) for p in faithful.env.phases] == [("coarse", 80.0), ("fine", 20.0)]
    assert faithful.env.phases[0].max_translation_m == 0.3
    assert faithful.env.pos_tolerance_m <= 0.01 and faithful.env.angle_tolerance_deg <= 5.0


def test_transfer_recipe_holds_out_gofa():
    r = load_recipe(RECIPES / "transfer.toml")
    assert r.env.robots == ["lrmate200id4s", "crx10ia"]


def test_quickstart_trains_all_three_robots_coarse_then_fine():
    r = load_recipe(RECIPES / "quickstart.toml")
    assert set(r.env.robots) == {"lrmate200id4s", "crx10ia", "gofa5"}
    coarse, fine = r.env.phases
    assert fine.max_translation_m < coarse.max_translation_m and fine.max_rotation_deg < coarse.max_rotation_deg


# ---------------------------------------------------------------- bad recipes

def test_unknown_key_suggests_the_closest(tmp_path):
    line = one_problem(write(tmp_path, "[ppo]\nlearnin_rate = 1e-3\n"))
    assert "r.toml" in line and "ppo.learnin_rate" in line and "unknown key" in line
    assert "did you mean 'ppo.learning_rate'?" in line


def test_unknown_table_suggests_the_closest(tmp_path):
    line = one_problem(write(tmp_path, "[rewrds]\nsuccess_bonus = { weight = 1.0 }\n"))
    assert "rewrds: unknown table" in line and "did you mean 'rewards'?" in line


def test_a_reward_weight_written_as_a_number_shows_the_term_table(tmp_path):
    line = one_problem(write(tmp_path, "[rewards]\nsuccess_bonus = 1.0\n"))
    assert "rewards.success_bonus: expected a table" in line and "success_bonus = { weight = 1.0 }" in line


def test_key_in_the_wrong_table_names_its_table(tmp_path):
    line = one_problem(write(tmp_path, "[ppo]\nnum_envs = 8\n"))
    assert "did you mean 'env.num_envs'?" in line


def test_nested_unknown_key(tmp_path):
    line = one_problem(write(tmp_path, "[env.obstacles]\nmax_cnt = 2\n"))
    assert "env.obstacles.max_cnt" in line and "did you mean 'env.obstacles.max_count'?" in line


def test_moved_keys_say_where_they_go(tmp_path):
    problems = problems_of(write(tmp_path, "[env]\nseed = 3\n[env.rewards]\nstep_cost = { weight = 0.1 }\n"))
    assert any("env.seed" in p and "run.seed" in p for p in problems)
    assert any("env.rewards" in p and "[rewards.<name>]" in p for p in problems)


@pytest.mark.parametrize("text,key,want", [
    ('[env]\nnum_envs = "64"\n', "env.num_envs", "expected an integer, got a string"),
    ("[env]\nnum_envs = 6.5\n", "env.num_envs", "expected an integer"),
    ("[ppo]\nlearning_rate = true\n", "ppo.learning_rate", "expected a number, got a boolean"),
    ('[env]\nrobots = "crx10ia"\n', "env.robots", "expected a list of strings"),
    ('[env]\nrobots = ["crx10ia", 2]\n', "env.robots[1]", "expected a string, got an integer 2; fix: write a string, e.g. \"name\""),
    ("[ppo]\nobs_normalization = 1\n", "ppo.obs_normalization", "expected a boolean"),
    ("[env]\nobstacles = 3\n", "env.obstacles", "expected a table"),
    ('[[phases]]\nname = "a"\nmax_translation_m = "big"\nmax_rotation_deg = 10.0\nuntil_step = 100\n',
     "phases[0].max_translation_m", "expected a number"),
])
def test_wrong_types(tmp_path, text, key, want):
    line = one_problem(write(tmp_path, text))
    assert f": {key}: " in line and want in line and "fix: write" in line


def test_integral_numbers_are_accepted_for_integers(tmp_path):
    r = load_recipe(write(tmp_path, '[[phases]]\nname = "a"\nmax_translation_m = 1\nmax_rotation_deg = 10\n'
                                    "until_step = 2e6\n"))
    assert r.total_steps == 2_000_000 and isinstance(r.total_steps, int)
    assert isinstance(r.env.phases[0].max_translation_m, float)


@pytest.mark.parametrize("text,key,want", [
    ("[ppo]\nlearning_rate = -1e-3\n", "ppo.learning_rate", "must be > 0"),
    ("[ppo]\nlearning_rate = 2.0\n", "ppo.learning_rate", "not a usable Adam step size"),
    ("[ppo]\ngamma = 1.5\n", "ppo.gamma", "outside (0, 1]"),
    ("[ppo]\ngamma = 0.0\n", "ppo.gamma", "outside (0, 1]"),
    ("[ppo]\nlam = -0.1\n", "ppo.lam", "outside [0, 1]"),
    ("[ppo]\nclip_param = 0.0\n", "ppo.clip_param", "must be > 0"),
    ('[ppo]\nschedule = "cosine"\n', "ppo.schedule", "not one of fixed, adaptive, linear"),
    ('[ppo]\nactivation = "rellu"\n', "ppo.activation", "not one of"),
    ("[ppo]\nactor_hidden_dims = []\n", "ppo.actor_hidden_dims", "at least one layer"),
    ("[env]\nnum_envs = 0\n", "env.num_envs", "outside [1, 1048576]"),
    ("[env]\npos_tolerance_m = 0.0\n", "env.pos_tolerance_m", "must be > 0"),
    ("[env]\nangle_tolerance_deg = -5.0\n", "env.angle_tolerance_deg", "outside (0, 180]"),
    ('[env]\nmode = "dynamics"\n', "env.mode", "not one of kinematic, dynamic"),
    ('[env]\naction_base = "oracle"\n', "env.action_base", "unknown key"),
    ("[actions]\njoint_path_residual = { gain = 0.0 }\n", "actions.joint_path_residual.gain", "must be > 0"),
    ("[actions]\njoint_path = {}\n", "actions.joint_path", "did you mean 'actions.joint_path_residual'?"),
    ("[actions]\n", "actions", "lists 0 action terms"),
    ("[rewards]\nproximity = { weight = -1.0 }\n", "rewards.proximity.weight", "is negative"),
    ("[rewards]\nproximity = { weight = 1.0, distance_m = 0.0 }\n", "rewards.proximity.distance_m", "must be > 0"),
    ("[rewards]\nproximity = {}\n", "rewards.proximity.weight", "is required"),
    ("[rewards]\nproximity = { weight = 1.0, distance = 0.1 }\n", "rewards.proximity.distance",
     "did you mean 'rewards.proximity.distance_m'?"),
    ("[observations]\nnearest_obstacles = { count = 4 }\n", "observations.nearest_obstacles.count",
     "more than env.obstacles.max_count"),
    ("[observations]\ntarget_position_fine = { scale_m = -0.01 }\n", "observations.target_position_fine.scale_m",
     "must be > 0"),
    ("[terminations]\nself_colision = {}\n", "terminations.self_colision",
     "did you mean 'terminations.self_collision'?"),
    ('[env]\nsafety_filter = true\n', "env.safety_filter", "did you mean 'eval.safety_filter'?"),
    ('[eval]\nsafety_filter = true\n',
     "eval.safety_filter", "needs probe steps"),
    ('[eval]\nstall_handover = true\n', "eval.stall_handover", "the action term is task_space_delta"),
    ("[rewards]\nresidual_on_clear_line = { weight = 1.0 }\n", "rewards.residual_on_clear_line",
     "reads the base_path_clear observation, which is not observed"),
    ("[env]\nik_damping = -0.1\n", "env.ik_damping", ">= 0"),
    ('[eval]\nstall_handover_branches = -1\n', "eval.stall_handover_branches", "must be >= 0"),
    ('[eval]\nstall_handover_steps = 0\n', "eval.stall_handover_steps", "must be >= 1"),
    ('[eval]\nsafety_filter = "eval"\n', "eval.safety_filter", "expected a boolean"),
    ("[env.obstacles]\nmin_count = 4\nmax_count = 3\n", "env.obstacles.min_count", "more than env.obstacles.max_count"),
    ("[rewards]\nsuccess_bonus = { weight = -1.0 }\n", "rewards.success_bonus.weight", "negative"),
    ('[run]\nname = "a b/c"\n', "run.name", "folder name"),
    ('[run]\ndevice = "gpu"\n', "run.device", "not a torch device"),
    ("[run]\nseed = 4294967296\n", "run.seed", "outside [0, 4294967295]"),
    ("[run]\nseed = -1\n", "run.seed", "outside [0, 4294967295]"),
    ("[env]\npos_tolerance_m = inf\n", "env.pos_tolerance_m", "not a finite number"),
    ("[env]\npos_tolerance_m = nan\n", "env.pos_tolerance_m", "not a finite number"),
    ("[rewards]\nsuccess_bonus = { weight = inf }\n", "rewards.success_bonus.weight", "not a finite number"),
    ("[ppo]\nlearning_rate = -inf\n", "ppo.learning_rate", "not a finite number"),
])
def test_out_of_range_values(tmp_path, text, key, want):
    line = one_problem(write(tmp_path, text))
    assert f": {key}: " in line and want in line and "; fix: " in line


def test_every_float_key_refuses_inf_and_nan(tmp_path):
    base = RECIPES / "quickstart.toml"
    floats = [spec.path.replace("[]", "[0]") for spec in all_keys() if spec.hint is float]
    assert len(floats) > 30
    for key in floats:
        for bad in ("inf", "-inf", "nan"):
            line = one_problem(base, [f"{key}={bad}"])
            assert f": {key}: = {bad} is not a finite number; fix: " in line and f"(--set {key}={bad})" in line


def test_an_env_batch_too_large_for_any_machine_is_refused_at_validation(tmp_path):
    lines = problems_of(write(tmp_path, "[env]\nnum_envs = 1000000000\n"))
    assert any(": env.num_envs: = 1000000000 is outside [1, 1048576]; fix: " in line for line in lines), lines


def test_a_set_into_an_unknown_table_names_the_set(tmp_path):
    line = one_problem(write(tmp_path, ""), ["pop.gamma=0.9"])
    assert "(--set pop.gamma=0.9): pop: unknown table" in line and "did you mean 'ppo'" in line


def test_a_spelled_out_table_name_gets_a_did_you_mean(tmp_path):
    line = one_problem(write(tmp_path, "[enviroment]\nnum_envs = 3\n"))
    assert "enviroment: unknown table; fix: did you mean 'env'?" in line


def test_robots_must_be_a_nonempty_distinct_list(tmp_path):
    assert "env.robots: is empty" in " ".join(problems_of(write(tmp_path, "[env]\nrobots = []\n")))
    assert "twice" in one_problem(write(tmp_path, '[env]\nrobots = ["crx10ia", "crx10ia"]\n'))


def test_unknown_robot_ids_are_left_to_the_registry(tmp_path):
    assert load_recipe(write(tmp_path, '[env]\nrobots = ["no_such_robot"]\n')).env.robots == ["no_such_robot"]


def test_fewer_envs_than_robots(tmp_path):
    line = one_problem(write(tmp_path, "[env]\nnum_envs = 2\n[ppo]\nnum_mini_batches = 1\n"))
    assert "env.num_envs: = 2 is smaller than the 3 robots" in line and "env.num_envs >= 3" in line


def test_robot_weights_one_per_robot(tmp_path):
    line = one_problem(write(tmp_path, "[env]\nrobot_weights = [1.0, 2.0]\n"))
    assert "env.robot_weights" in line and "2 entries for 3 robots" in line


def test_mini_batches_must_divide_the_rollout(tmp_path):
    line = one_problem(write(tmp_path, "[env]\nnum_envs = 25\n[ppo]\nnum_steps_per_env = 1638\nnum_mini_batches = 20\n"))
    assert "ppo.num_mini_batches: = 20 does not divide" in line and "40950" in line and "nearest: 21" in line


@pytest.mark.parametrize("phases,key,want", [
    ("phases = []\n", "phases", "is empty"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 500000\n'
     '[[phases]]\nname = "b"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 500000\n',
     "phases[1].until_step", "must be larger than phases[0].until_step = 500000"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.0\nmax_rotation_deg = 10.0\nuntil_step = 500000\n',
     "phases[0].max_translation_m", "must be > 0"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = -1.0\nuntil_step = 500000\n',
     "phases[0].max_rotation_deg", "outside (0, 180]"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 0\n',
     "phases[0].until_step", "must be > 0"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 500000\n'
     '[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 900000\n',
     "phases[1].name", "used by phases[0] too"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.1\nuntil_step = 500000\n', "phases[0].max_rotation_deg", "is required"),
    ('[phases]\nname = "a"\n', "phases", "array of tables"),
    ('[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 100\n',
     "phases[0].until_step", "less than one PPO iteration"),
])
def test_inconsistent_phases(tmp_path, phases, key, want):
    line = one_problem(write(tmp_path, phases))
    assert f": {key}: " in line and want in line


def test_all_problems_are_reported_at_once_one_line_each(tmp_path):
    path = write(tmp_path, "[ppo]\nlearnin_rate = 1\ngamma = 2.0\n[env]\nnum_envs = -1\n[bogus]\n")
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    problems = info.value.problems
    assert len(problems) == 4
    assert all(line.startswith(f"{path}: ") and "; fix: " in line for line in problems)
    message = str(info.value)
    assert message.splitlines()[0] == f"invalid recipe {path} (4 problems):"
    assert message.splitlines()[1:] == problems
    assert isinstance(info.value, TaskspaceError)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(RecipeError, match="recipe file not found"):
        load_recipe(tmp_path / "nope.toml")
    with pytest.raises(RecipeError, match=r"not valid TOML .*line 2"):
        load_recipe(write(tmp_path, "[ppo]\nlearning_rate = = 3\n"))


MAY_BE_NEGATIVE = ("env.workspace.floor_z_m", "env.workspace.z_min_m")  # heights


@pytest.mark.parametrize("spec", [s for s in all_keys() if s.hint in (int, float) and s.path not in MAY_BE_NEGATIVE],
                         ids=lambda s: s.path)
def test_every_numeric_key_has_a_range_check(spec):
    """A new numeric field without a rule in tscli/recipe/validate.py fails here."""
    key = spec.path.replace("[]", "[0]")
    value = "-1000000000" if spec.hint is int else "-1e9"
    with pytest.raises(RecipeError) as info:
        load_recipe(RECIPES / "quickstart.toml", [f"{key}={value}"])
    assert any(f": {key}: " in line for line in info.value.problems), info.value.problems


# ---------------------------------------------------------------- --set

def test_overrides_change_values():
    r = load_recipe(RECIPES / "quickstart.toml", [
        "ppo.learning_rate=5e-4", 'env.robots=["crx10ia"]', "phases[1].max_rotation_deg=7.5",
        "phases.0.until_step=400000", "run.name=my-run", "run.device=cuda:0", "env.obstacles.max_count=5",
        "rewards.success_bonus.weight=3", "observations.time_left=false"])
    assert r.ppo.learning_rate == 5e-4 and r.env.robots == ["crx10ia"]
    assert r.env.phases[1].max_rotation_deg == 7.5 and r.env.phases[0].until_step == 400_000
    assert r.run.name == "my-run" and r.run.device == "cuda:0"
    assert r.env.obstacles.max_count == 5 and r.env.rewards["success_bonus"].weight == 3.0
    assert "time_left" not in r.env.observations and "clearances" in r.env.observations


def test_a_set_of_a_term_keeps_the_default_terms():
    r = load_recipe(RECIPES / "paper.toml", ["rewards.proximity.weight=2.0"])
    assert r.env.rewards["proximity"].weight == 2.0 and r.env.rewards["position_progress"].weight == 10.0


def test_override_replaces_a_whole_list_of_tables():
    r = load_recipe(RECIPES / "quickstart.toml", [
        'phases=[{name = "only", max_translation_m = 0.05, max_rotation_deg = 10.0, until_step = 100000}]'])
    assert [p.name for p in r.env.phases] == ["only"] and r.total_steps == 100_000


def test_override_does_not_touch_the_file_dict():
    raw = tomllib.loads((RECIPES / "quickstart.toml").read_text())
    recipe_from_dict(raw, overrides=["env.num_envs=12"])
    assert raw["env"]["num_envs"] == 256


@pytest.mark.parametrize("arg,want", [
    ("ppo.learning_rate", "expected KEY=VALUE"),
    ("=3", "the key is empty"),
    ("ppo..learning_rate=3", "is not a key path"),
    ("ppo.learning-rate=3", "is not a key path"),
    ("ppo.learning_rate=", "the value is empty"),
    ('env.robots=["crx10ia"', "is not a TOML value"),
    ("env.num_envs=1 2", "is not a TOML value"),
    ("phases[7].name=x", "has 2 entries, index 7 is out of range"),
    ("ppo.learning_rate.x=1", "'ppo.learning_rate' is a value, not a table"),
    ("env[0]=1", "'env' is not a list"),
])
def test_bad_set_syntax(arg, want):
    with pytest.raises(RecipeError) as info:
        load_recipe(RECIPES / "quickstart.toml", [arg])
    message = str(info.value)
    assert message.startswith(f"--set {arg}: ") and want in message and "; fix: " in message


def test_unknown_set_key_is_marked_and_gets_a_suggestion():
    line = one_problem(RECIPES / "quickstart.toml", ["ppo.clip_parm=0.1"])
    assert line.startswith(f"{RECIPES / 'quickstart.toml'} (--set ppo.clip_parm=0.1): ppo.clip_parm: unknown key")
    assert "did you mean 'ppo.clip_param'?" in line


def test_out_of_range_set_value_is_marked():
    line = one_problem(RECIPES / "quickstart.toml", ["ppo.gamma=1.5"])
    assert "(--set ppo.gamma=1.5): ppo.gamma: = 1.5 is outside (0, 1]" in line


# ---------------------------------------------------------------- resolved recipe, docs

@pytest.mark.parametrize("name", ["paper", "paper-faithful", "quickstart", "transfer", "best", "cells", "process", "motion"])
def test_resolved_recipe_round_trips(name, tmp_path):
    recipe = load_recipe(RECIPES / f"{name}.toml")
    text = dump_recipe(recipe, header=f"resolved from recipes/{name}.toml")
    again = load_recipe(write(tmp_path, text, "resolved.toml"))
    assert again == recipe
    assert recipe_to_dict(again) == tomllib.loads(text)


def test_empty_recipe_is_all_defaults(tmp_path):
    r = load_recipe(write(tmp_path, "", "defaults.toml"))
    assert r.run.name == "defaults" and len(r.env.phases) >= 1


def test_docs_list_every_key_with_type_unit_and_default():
    from tscli.recipe.doc import row_prefix

    doc = (ROOT / "docs" / "recipes.md").read_text()
    sections = {}
    for chunk in doc.split("\n## ")[1:]:
        title = chunk.splitlines()[0].strip().strip("`")
        sections[title] = chunk
    missing = []
    for spec in all_keys():
        title = "[[phases]]" if spec.table == "phases" else f"[{spec.table}]"
        if row_prefix(spec) not in sections.get(title, ""):
            missing.append(f"{title} {row_prefix(spec)}")
    assert not missing, "docs/recipes.md is out of date (python -m tscli.recipe.doc):\n" + "\n".join(missing)
    stale = []
    for title, chunk in sections.items():
        names = {s.name for s in all_keys() if ("[[phases]]" if s.table == "phases" else f"[{s.table}]") == title}
        if not names:
            continue
        for line in chunk.splitlines():
            if line.startswith("| `") and line.split("`")[1] not in names:
                stale.append(f"{title} {line.split('`')[1]}")
    assert not stale, "docs/recipes.md lists keys that do not exist:\n" + "\n".join(stale)


# ---------------------------------------------------------------- rsl-rl

class DummyVecEnv:
    """A tiny rsl-rl VecEnv: reward for actions close to a fixed point of the observation."""

    def __init__(self, num_envs: int, obs_dim: int = 8, episode_length: int = 10):
        self.num_envs, self.num_actions = num_envs, 6
        self.max_episode_length = episode_length
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.device, self.cfg = "cpu", {}
        self.obs = torch.randn(num_envs, obs_dim)

    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": self.obs.clone()}, batch_size=[self.num_envs])

    def step(self, actions):
        reward = -(actions - self.obs[:, :6]).square().sum(-1)
        self.episode_length_buf += 1
        time_outs = self.episode_length_buf >= self.max_episode_length
        self.episode_length_buf[time_outs] = 0
        self.obs[time_outs] = torch.randn(int(time_outs.sum()), self.obs.shape[1])
        return self.get_observations(), reward, time_outs.long(), {"time_outs": time_outs, "log": {}}


@pytest.fixture
def one_thread():
    """rsl-rl updates of small nets: 1 thread is many times faster than 2 here (measurements.md)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _runner(recipe, tmp_path):
    from rsl_rl.env import VecEnv
    from rsl_rl.runners import OnPolicyRunner

    VecEnv.register(DummyVecEnv)
    env = DummyVecEnv(recipe.env.num_envs)
    torch.manual_seed(0)
    return OnPolicyRunner(env, to_rsl_rl_config(recipe), log_dir=str(tmp_path / "log"), device="cpu")


def test_rsl_rl_accepts_the_paper_mapping(tmp_path, one_thread):
    recipe = load_recipe(RECIPES / "paper.toml", ["ppo.num_steps_per_env=40"])  # 1000 samples, 20 × 50
    runner = _runner(recipe, tmp_path)
    alg = runner.alg
    assert (alg.learning_rate, alg.gamma, alg.lam, alg.clip_param) == (3e-4, 0.99, 0.95, 0.2)
    assert (alg.num_learning_epochs, alg.num_mini_batches, alg.schedule) == (3, 20, "fixed")
    assert alg.storage.num_transitions_per_env == 40 and alg.storage.num_envs == 25
    linears = [m for m in alg.actor.mlp if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in linears[:-1]] == [256, 256]
    assert any(isinstance(m, torch.nn.SiLU) for m in alg.actor.mlp)  # "swish"
    before = [p.clone() for p in alg.actor.parameters()]
    runner.learn(1)
    assert (tmp_path / "log" / "model_0.pt").is_file()
    assert any(not torch.equal(a, b) for a, b in zip(before, alg.actor.parameters()))


def test_rsl_rl_accepts_the_quickstart_mapping(tmp_path, one_thread):
    recipe = load_recipe(RECIPES / "quickstart.toml", [
        "env.num_envs=8", "ppo.num_steps_per_env=8", "ppo.num_mini_batches=2",
        "ppo.actor_hidden_dims=[16, 16]", "ppo.critic_hidden_dims=[32]", "ppo.init_noise_std=0.5"])
    runner = _runner(recipe, tmp_path)
    assert runner.alg.schedule == recipe.ppo.schedule == "fixed" and runner.alg.actor.obs_normalization
    assert [m.out_features for m in runner.alg.critic.mlp if isinstance(m, torch.nn.Linear)] == [32, 1]
    assert torch.allclose(runner.alg.actor.distribution.std_param, torch.full((6,), 0.5))
    runner.learn(1)
    assert (tmp_path / "log" / "model_0.pt").is_file()


def test_rsl_rl_config_is_fresh_each_call():
    recipe = load_recipe(RECIPES / "quickstart.toml")
    a, b = to_rsl_rl_config(recipe), to_rsl_rl_config(recipe)
    a["algorithm"]["learning_rate"] = 1.0
    assert b["algorithm"]["learning_rate"] == recipe.ppo.learning_rate
    assert a["obs_groups"] == {"actor": ["policy"], "critic": ["policy"]}
    assert "policy" not in a and "empirical_normalization" not in a  # rsl-rl 2.x–3.x keys


# ---------------------------------------------------------------- CLI

def _taskspace(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from tscli.cli.app import main; main()", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def _main(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """Run the console entry point in-process from the repository root: (exit code, stdout, stderr)."""
    monkeypatch.chdir(ROOT)
    return run_main(capsys, monkeypatch, *args)


def test_dry_run_valid_exits_0_and_prints_recipe_and_rsl_rl_config():
    out = _taskspace("train", "--dry-run", "recipes/paper.toml", "--set", "ppo.learning_rate=1e-4")
    assert out.returncode == 0, out.stderr
    assert "valid" in out.stdout and "learning_rate = 0.0001" in out.stdout
    assert '"class_name": "MLPModel"' in out.stdout and '"num_steps_per_env": 1640' in out.stdout
    assert "41,000 samples/iteration" in out.stdout


def test_dry_run_resolved_recipe_output_loads_back(monkeypatch, capsys, tmp_path):
    code, out, _ = _main(monkeypatch, capsys, "train", "--dry-run", "recipes/quickstart.toml", "--name", "cli-name")
    assert code == 0
    toml_text = out.split("resolved recipe", 1)[1].split("rsl-rl OnPolicyRunner config", 1)[0]
    toml_text = "\n".join(line for line in toml_text.splitlines() if not line.strip().startswith("─"))
    resolved = recipe_from_dict(tomllib.loads(toml_text))
    assert resolved == load_recipe(RECIPES / "quickstart.toml", ["run.name=cli-name"])


@pytest.mark.parametrize("args,want", [
    (["--set", "ppo.learning_rate"], "expected KEY=VALUE"),
    (["--set", "ppo.learnin_rate=1e-3", "--set", "ppo.gamma=2.0"], "did you mean 'ppo.learning_rate'?"),
    (["--set", "phases=[]"], "phases: is empty"),
])
def test_dry_run_invalid_exits_2_with_the_problems(monkeypatch, capsys, args, want):
    code, out, err = _main(monkeypatch, capsys, "train", "--dry-run", "recipes/quickstart.toml", *args)
    assert code == 2 and want in err and "resolved recipe" not in out


def test_dry_run_lists_every_problem_in_a_bad_file(monkeypatch, capsys, tmp_path):
    bad = write(tmp_path, "[ppo]\nlearnin_rate = 1e-3\ngamma = 2.0\n[[phases]]\nname = 3\n")
    code, _, err = _main(monkeypatch, capsys, "train", "--dry-run", str(bad))
    assert code == 2
    assert "(6 problems)" in err and err.count(str(bad)) >= 7
    assert "[[phases]]" in err  # the fix text keeps its brackets (no rich markup eaten)


def test_progress_display_shows_metrics_and_eta():
    from rich.console import Console

    from tscli.cli.train_progress import TrainProgress, _eta_seconds

    console = Console(file=io.StringIO(), width=200, force_terminal=False)
    with TrainProgress(console, 1000, "coarse") as progress:
        progress.update({"step": 0, "total_steps": 1000, "fps": None, "success_rate": None,
                         "final_distance_m": None, "final_angle_deg": None, "phase": "coarse", "iteration": 0})
        progress.update({"step": 500, "total_steps": 1000, "fps": 100.0, "success_rate": 0.5,
                         "final_distance_m": 0.0123, "final_angle_deg": 4.2, "phase": "fine", "iteration": 3})
        task = progress.progress.tasks[0]
        assert task.completed == 500 and task.fields["phase"] == "fine"
        assert task.fields["dist"] == "12.3 mm" and task.fields["success"] == "0.50"
        assert progress.summary() == "success 0.500, final distance 12.3 mm, final angle 4.20°"
    with TrainProgress(console, 1000, "coarse", every=5) as progress:
        progress.update({"step": 400, "total_steps": 1000, "iteration": 4, "phase": "coarse"})
        assert progress.progress.tasks[0].completed == 0 and progress.last["step"] == 400
        progress.update({"step": 500, "total_steps": 1000, "iteration": 5, "phase": "coarse"})
        assert progress.progress.tasks[0].completed == 500
        progress.update({"step": 1000, "total_steps": 1000, "iteration": 6, "phase": "fine"})
        assert progress.progress.tasks[0].completed == 1000  # the end is always shown
    assert _eta_seconds({"fps_value": 100.0}, 500, 1000) == 5.0
    assert _eta_seconds({"fps_value": None}, 0, 1000) is None
    assert "fine" in console.file.getvalue()


def test_progress_display_leaves_no_bar_when_train_is_refused_before_its_first_iteration():
    from rich.console import Console

    from tscli.cli.train_progress import TrainProgress

    shown = Console(file=io.StringIO(), width=200, force_terminal=False)
    with TrainProgress(shown, 1000, "coarse"):
        pass
    assert "0/1,000 steps" in shown.file.getvalue()  # a run that starts shows its bar
    refused = Console(file=io.StringIO(), width=200, force_terminal=False)
    with pytest.raises(RuntimeError):
        with TrainProgress(refused, 1000, "coarse"):
            raise RuntimeError("refused")
    assert "steps" not in refused.file.getvalue()


def test_train_without_a_recipe_is_refused(monkeypatch, capsys):
    code, _, err = _main(monkeypatch, capsys, "train")
    assert code == 2 and "no recipe given" in err


def test_paper_run_length_in_iterations():
    r = load_recipe(RECIPES / "paper.toml")
    assert r.num_iterations == 49 and r.num_iterations * r.steps_per_iteration >= r.total_steps


@pytest.mark.parametrize("name", ["best", "paper", "transfer"])
def test_the_committed_run_recipes_are_in_todays_layout(name):
    # The stored recipe of a committed run loads as it is written (an old key would be refused),
    # and every key it writes is one today's dump writes, with the value it holds.
    path = ROOT / "docs/results" / name / "recipe.toml"
    stored = tomllib.loads(path.read_text())
    today = tomllib.loads(dump_recipe(load_recipe(path)))

    def leaves(doc, prefix=""):
        for key, value in doc.items():
            if isinstance(value, dict) and value:
                yield from leaves(value, f"{prefix}{key}.")
            else:
                yield f"{prefix}{key}", value

    written, dumped = dict(leaves(stored)), dict(leaves(today))
    assert written and all(key in dumped and dumped[key] == value for key, value in written.items())


def test_the_best_run_recipe_is_the_best_recipe():
    assert load_recipe(ROOT / "docs/results/best/recipe.toml") == load_recipe(RECIPES / "best.toml",
                                                                             ['run.name="best"'])


def test_a_key_of_an_older_version_is_an_unknown_key(tmp_path):
    line = one_problem(write(tmp_path, '[env]\naction_curve = "linear"\n'))
    assert ": env.action_curve: unknown key" in line


def test_extends_merges_tables_key_by_key_and_replaces_phases(tmp_path):
    write(tmp_path, '[env]\nnum_envs = 96\nepisode_length = 77\n[ppo]\ngamma = 0.9\n'
                    '[[phases]]\nname = "a"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 10000\n'
                    '[[phases]]\nname = "b"\nmax_translation_m = 0.1\nmax_rotation_deg = 10.0\nuntil_step = 20000\n',
          "base.toml")
    (tmp_path / "sub").mkdir()
    child = write(tmp_path, 'extends = "../base.toml"\n[env]\nnum_envs = 48\n'
                            '[[phases]]\nname = "only"\nmax_translation_m = 0.05\nmax_rotation_deg = 5.0\n'
                            'until_step = 30000\n', "sub/child.toml")
    recipe = load_recipe(child)
    assert recipe.env.num_envs == 48 and recipe.env.episode_length == 77 and recipe.ppo.gamma == 0.9
    assert [p.name for p in recipe.env.phases] == ["only"] and recipe.run.name == "child"


def test_transfer_states_only_what_differs_from_best():
    transfer, best = load_recipe(RECIPES / "transfer.toml"), load_recipe(RECIPES / "best.toml")
    assert transfer.env.robots == ["lrmate200id4s", "crx10ia"] and transfer.run.name == "transfer"
    transfer.env.robots, transfer.run.name = best.env.robots, best.run.name
    assert transfer == best
    assert len([l for l in (RECIPES / "transfer.toml").read_text().splitlines() if l and not l.startswith("#")]) <= 6


@pytest.mark.parametrize("text,want", [
    ('extends = "missing.toml"\n', "extends: 'missing.toml' is not a file"),
    ("extends = 3\n", "extends: expected the path of a recipe file"),
    ('extends = "r.toml"\n', "extends: 'r.toml' leads back to r.toml"),
])
def test_bad_extends_is_a_one_line_error(tmp_path, text, want):
    path = write(tmp_path, text)
    with pytest.raises(RecipeError) as info:
        load_recipe(path)
    assert str(info.value).startswith(f"{path}: {want}") and "fix: " in str(info.value)


def test_a_bad_key_of_an_extended_recipe_names_the_file_that_has_it(tmp_path):
    write(tmp_path, '[ppo]\nlearnin_rate = 1e-3\n[env]\nnum_envs = -3\n', "grand.toml")
    write(tmp_path, 'extends = "grand.toml"\n[ppo]\ngamma = 2.0\n'
                    '[[phases]]\nname = "a"\nmax_translation_m = -0.1\nmax_rotation_deg = 10.0\nuntil_step = 100000\n',
          "parent.toml")
    (tmp_path / "sub").mkdir()
    child = write(tmp_path, 'extends = "../parent.toml"\n[env]\nepisode_length = 0\n', "sub/child.toml")
    lines = problems_of(child)
    grand, parent = tmp_path / "grand.toml", tmp_path / "parent.toml"
    assert f"{grand}: ppo.learnin_rate: unknown key; fix: did you mean 'ppo.learning_rate'?" in lines, lines
    assert any(line.startswith(f"{grand}: env.num_envs: = -3") for line in lines), lines
    assert any(line.startswith(f"{parent}: ppo.gamma: = 2.0") for line in lines), lines
    assert any(line.startswith(f"{parent}: phases[0].max_translation_m") for line in lines), lines
    assert any(line.startswith(f"{child}: env.episode_length: = 0") for line in lines), lines
    # a child's value over the parent's, and a --set, are the child's (the file named on the command line)
    write(tmp_path, 'extends = "../parent.toml"\n[ppo]\nlearnin_rate = 1e-3\n', "sub/child.toml")
    assert f"{child}: ppo.learnin_rate: unknown key; fix: did you mean 'ppo.learning_rate'?" in problems_of(child)
    assert any(line.startswith(f"{child} (--set env.num_envs=0): env.num_envs")
               for line in problems_of(child, ["env.num_envs=0"]))


TINY_SPLIT = ('[env]\nnum_envs = 6\nrobots = ["lrmate200id4s"]\n[ppo]\nnum_steps_per_env = 10\nnum_mini_batches = 3\n'
              '[[phases]]\nname = "fine"\nmax_translation_m = 0.05\nmax_rotation_deg = 10.0\nuntil_step = 600\n')


@pytest.mark.parametrize("value,got", [('"six"', 'a string "six"'), ("2.5", "a number 2.5")])
def test_a_mistyped_num_envs_is_the_only_problem(tmp_path, value, got):
    """The checks that read env.num_envs (the mini-batch split, one iteration within the last
    until_step) would run on its default of 64 envs: they are not reported."""
    path = write(tmp_path, TINY_SPLIT)
    assert load_recipe(path).steps_per_iteration == 60
    line = one_problem(path, [f"env.num_envs={value}"])
    assert f"env.num_envs: expected an integer, got {got}" in line
    # the same checks with 64 envs written as an integer: both problems are the recipe's
    keys = [line.split(": ")[1] for line in problems_of(path, ["env.num_envs=64"])]
    assert keys == ["ppo.num_mini_batches", "phases[0].until_step"], keys
