"""Where each recipe table lives in `Recipe`, and every key with its type and default.

Recipe layout (TOML):

    [run]            → Recipe.run            (RunConfig)
    [env]            → Recipe.env            (EnvConfig, scalar and list fields)
    [env.obstacles]  → Recipe.env.obstacles  (ObstacleConfig), likewise workspace, tool,
                       targets, sim2real
    [actions.<name>], [observations.<name>], [rewards.<name>], [terminations.<name>]
                     → Recipe.env.actions etc.: the MDP's terms, name → parameters (TERM_TABLES)
    [[phases]]       → Recipe.env.phases     (list of PhaseConfig, in order)
    [ppo]            → Recipe.ppo            (PPOConfig)
    [eval]           → Recipe.eval           (EvalConfig: runtime layers of eval and render)

Key paths in messages and `--set` use the recipe's spelling: "reward.success_bonus",
"phases[1].until_step" (0-based), "env.obstacles.max_count".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from tscli.env.config import EnvConfig, PhaseConfig
from tscli.recipe.schema import PPOConfig, Recipe, RunConfig
from tscli.runtime.config import EvalConfig
from tscli.toml_reader import field_default, field_hints, is_table_type

TOP_TABLES: dict[str, tuple[type, tuple[str, ...]]] = {
    "run": (RunConfig, ("run",)),
    "env": (EnvConfig, ("env",)),
    "phases": (PhaseConfig, ("env", "phases")),
    "ppo": (PPOConfig, ("ppo",)),
    "eval": (EvalConfig, ("eval",)),
}
"""Top-level recipe table → (dataclass, attribute path in `Recipe`). `phases` is an array of tables."""

TERM_TABLES = ("actions", "observations", "rewards", "terminations", "scenes")
"""Top-level tables of MDP terms (each `Recipe.env.<table>`, a dict name → parameter dataclass)."""


def term_registry(kind: str) -> dict[str, type]:
    """Term name → parameter dataclass of one TERM_TABLES kind, in the term order."""
    if kind == "actions":
        from tscli.env.actions import ACTION_TERMS
        return {name: params for name, (_, params) in ACTION_TERMS.items()}
    if kind == "observations":
        from tscli.env.observations import OBSERVATION_TERMS
        return {name: term.params for name, term in OBSERVATION_TERMS.items()}
    if kind == "rewards":
        from tscli.env.rewards import REWARD_TERMS
        return {name: term.params for name, term in REWARD_TERMS.items()}
    if kind == "scenes":
        from tscli.env.scenes import SCENE_TERMS
        return {name: term.params for name, term in SCENE_TERMS.items()}
    from tscli.env.terminations import TERMINATION_TERMS
    return {name: term.params for name, term in TERMINATION_TERMS.items()}


def default_term_tables(kind: str) -> dict[str, dict[str, Any]]:
    """The TOML tables of a kind's default terms (what a recipe without that table gets)."""
    return {name: dataclasses.asdict(params) for name, params in getattr(EnvConfig(), kind).items()}


MOVED_KEYS: dict[str, str] = {
    "env.actions": "write the action term as a top-level [actions.<name>] table",
    "env.observations": "write the observation terms as top-level [observations.<name>] tables",
    "env.rewards": "write the reward terms as top-level [rewards.<name>] tables",
    "env.terminations": "write the termination terms as top-level [terminations.<name>] tables",
    "env.scenes": "write the scene generators as top-level [scenes.<name>] tables",
    "env.phases": "write the phases as top-level [[phases]] tables",
    "env.seed": "the seed is set once, as run.seed",
}
"""EnvConfig fields that the recipe spells elsewhere, with the fix shown when found under [env]."""



@dataclass(frozen=True)
class KeySpec:
    """One leaf key of the recipe.

    Attributes:
        path: recipe key path; phase keys are written "phases[].name".
        table: the table that holds it ("env.obstacles", "phases").
        name: the key inside its table.
        hint: its Python type (int, float, str, bool, list[str], ...).
        default: the value used when the key is left out (`dataclasses.MISSING` if required).
        owner: the dataclass that has the field.
    """

    path: str
    table: str
    name: str
    hint: Any
    default: Any
    owner: type


def table_fields(table: str, cls: type) -> list[tuple[dataclasses.Field, Any]]:
    """Fields that a recipe table may set: (field, hint), without moved keys and sub-tables' own."""
    hints = field_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls) if f"{table}.{f.name}" not in MOVED_KEYS]


@lru_cache(maxsize=1)
def all_keys() -> tuple[KeySpec, ...]:
    """Every leaf key of the recipe, table by table, in dataclass field order."""
    specs: list[KeySpec] = []

    def walk(table: str, cls: type, prefix: str) -> None:
        nested = []
        for f, hint in table_fields(table, cls):
            if is_table_type(hint):
                nested.append((f"{table}.{f.name}", hint))
                continue
            specs.append(KeySpec(f"{prefix}.{f.name}", table, f.name, hint, field_default(f), cls))
        for sub, sub_cls in nested:
            walk(sub, sub_cls, sub)

    for table, (cls, _) in TOP_TABLES.items():
        walk(table, cls, "phases[]" if table == "phases" else table)
    return tuple(specs)


def table_names() -> list[str]:
    """Every recipe table, top-level and nested ("run", "env", "env.obstacles", ...)."""
    names: list[str] = []
    for spec in all_keys():
        if spec.table not in names:
            names.append(spec.table)
    return names


def get_path(recipe: Recipe, attrs: tuple[str, ...]) -> Any:
    """The object at an attribute path of a Recipe, e.g. ("env", "reward")."""
    obj: Any = recipe
    for attr in attrs:
        obj = getattr(obj, attr)
    return obj
