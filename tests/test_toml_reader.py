"""The shared TOML reader (tscli.toml_reader): a table into a dataclass, every problem one line."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from typing import Any, Literal

import pytest

from tscli.toml_reader import INVALID, Problem, TomlReader, key, toml_value, type_name


@dataclass(kw_only=True)
class Pad:
    name: str = key(nonempty=True, example='"left"')
    size_m: tuple[float, float, float] = key(bound=">0", example="[0.1, 0.1, 0.1]")


@dataclass(kw_only=True)
class Limits:
    speed: float = key(1.0, bound=">0")
    count: int = key(0, bound=">=0")


@dataclass(kw_only=True)
class Machine:
    id: str = key(example='"m1"')
    mode: Literal["fast", "slow"] = key("fast", noun="mode")
    enabled: bool = True
    tags: list[str] = key(factory=list)
    weights: list[float] = key(factory=list)
    joints: tuple[float, ...] | None = key(None, nonempty=True)
    limits: Limits = field(default_factory=Limits)
    pads: list[Pad] = key(factory=list)
    extra: dict[str, Any] = key(factory=dict)


def read(text: str, **options: Any) -> tuple[Any, list[Problem]]:
    reader = TomlReader(**options)
    return reader.table(tomllib.loads(text), Machine, "", ""), reader.problems


def lines(problems: list[Problem]) -> list[str]:
    return [p.line("m.toml") for p in problems]


def test_a_valid_table_becomes_the_dataclass_with_nested_tables_and_arrays_of_tables():
    got, problems = read('id = "m"\nmode = "slow"\ntags = ["a"]\nweights = [1, 2.5]\njoints = [0, 90]\n'
                         '[limits]\nspeed = 2\n[extra]\nanything = [1, "x"]\n'
                         '[[pads]]\nname = "l"\nsize_m = [1, 2, 3]\n[[pads]]\nname = "r"\nsize_m = [0.5, 0.5, 0.5]\n')
    assert problems == []
    assert got == Machine(id="m", mode="slow", tags=["a"], weights=[1.0, 2.5], joints=(0.0, 90.0),
                          limits=Limits(speed=2.0), pads=[Pad(name="l", size_m=(1.0, 2.0, 3.0)),
                                                          Pad(name="r", size_m=(0.5, 0.5, 0.5))],
                          extra={"anything": [1, "x"]})
    assert isinstance(got.limits.speed, float) and isinstance(got.weights[0], float)
    assert read('id = "m"\n')[0] == Machine(id="m")  # every optional key takes its default


def test_an_unknown_key_gets_the_closest_key_or_the_valid_ones():
    _, problems = read('id = "m"\nmoed = "fast"\n[limits]\nsped = 2\nzzz = 1\n')
    assert lines(problems) == [
        "m.toml: moed: unknown key; fix: did you mean 'mode'?",
        "m.toml: limits.sped: unknown key; fix: did you mean 'speed'?",
        "m.toml: limits.zzz: unknown key; fix: remove it; valid keys in [limits]: speed, count",
    ]
    _, problems = read('id = "m"\n[limits]\nsped = 2\n', qualified=True)
    assert problems[0].fix == "did you mean 'limits.speed'?"


def test_an_unknown_key_of_another_table_and_a_moved_key_name_where_they_belong():
    homes = {"speed": "limits"}
    _, problems = read('id = "m"\nspeed = 2\nextra = {}\n',
                       elsewhere=lambda table, name: f"'{name}' belongs in [{homes[name]}]" if name in homes else None,
                       moved={".extra": "write it as [more] instead"})
    assert lines(problems) == ["m.toml: speed: unknown key; fix: 'speed' belongs in [limits]",
                               "m.toml: extra: is not a key of this table; fix: write it as [more] instead"]


@pytest.mark.parametrize("text, line", [
    ('id = 3\n', 'm.toml: id: expected a string, got an integer 3; fix: write a string, e.g. id = "m1"'),
    ('id = "m"\nenabled = 1\n', "m.toml: enabled: expected a boolean, got an integer 1; fix: write a boolean, "
                                "e.g. enabled = true"),
    ('id = "m"\nlimits = 3\n', "m.toml: limits: expected a table, got an integer 3; fix: write [limits] as a "
                               "table of keys"),
    ('id = "m"\n[limits]\ncount = 1.5\n', "m.toml: limits.count: expected an integer, got a number 1.5; fix: "
                                          "write an integer, e.g. count = 0"),
    ('id = "m"\n[limits]\nspeed = nan\n', "m.toml: limits.speed: = nan is not a finite number; fix: write a "
                                          "finite number, e.g. speed = 1.0"),
    ('id = "m"\ntags = ["a", 2]\n', 'm.toml: tags[1]: expected a string, got an integer 2; fix: write a string, '
                                    'e.g. "name"'),
    ('id = "m"\ntags = "a"\n', 'm.toml: tags: expected a list of strings, got a string "a"; fix: write a list of '
                               'strings, e.g. tags = ["name"]'),
    ('id = "m"\nweights = [1, "x"]\n', 'm.toml: weights[1]: expected a number, got a string "x"; fix: write a '
                                       'number, e.g. 0.5'),
    ('id = "m"\njoints = [1, "x"]\n', 'm.toml: joints: must be a non-empty list of finite numbers, got [1, "x"]; '
                                      'fix: write joints = [0.5]'),
    ('id = "m"\njoints = []\n', "m.toml: joints: must be a non-empty list of finite numbers, got []; fix: write "
                                "joints = [0.5]"),
    ('id = "m"\nmode = "fats"\n', "m.toml: mode: 'fats' is not a mode; fix: did you mean 'fast'?"),
    ('id = "m"\nmode = "off"\n', "m.toml: mode: 'off' is not a mode; fix: write one of fast, slow"),
    ('id = "m"\nextra = 1\n', "m.toml: extra: expected a table, got an integer 1; fix: write [extra] as a table "
                              "of keys"),
])
def test_a_wrong_type_is_one_line_with_the_fix_and_leaves_the_default(text, line):
    got, problems = read(text)
    assert lines(problems) == [line]
    if got is not INVALID:  # the field kept its default
        assert got == Machine(id="m")


@pytest.mark.parametrize("text, line", [
    ('id = "m"\n[limits]\nspeed = 0\n', "m.toml: limits.speed: = 0 must be > 0; fix: write speed = 1.0"),
    ('id = "m"\n[limits]\ncount = -1\n', "m.toml: limits.count: = -1 must be >= 0; fix: write count = 0"),
    ('id = "m"\n[[pads]]\nname = "p"\nsize_m = [1, 0, 1]\n', "m.toml: pads[0].size_m: must be 3 positive finite "
                                                           "numbers, got [1, 0, 1]; fix: write size_m = [0.1, 0.1, 0.1]"),
    ('id = "m"\n[[pads]]\nname = "p"\nsize_m = [1, 1]\n', "m.toml: pads[0].size_m: must be 3 positive finite "
                                                         "numbers, got [1, 1]; fix: write size_m = [0.1, 0.1, 0.1]"),
    ('id = "m"\n[[pads]]\nname = ""\nsize_m = [1, 1, 1]\n', 'm.toml: pads[0].name: expected a non-empty string, '
                                                           'got an empty string; fix: write name = "left"'),
])
def test_bounds_and_fixed_lengths(text, line):
    assert lines(read(text)[1]) == [line]


def test_a_missing_required_key_is_named_with_its_table_and_the_table_is_invalid():
    got, problems = read("")
    assert got is INVALID
    assert lines(problems) == ['m.toml: id: is required; fix: add id = "m1" at the top of the file']
    got, problems = read('id = "m"\n[[pads]]\nname = "p"\n', missing="is missing")
    assert got == Machine(id="m")  # the item and so the array failed; the file keeps the default (no pads)
    assert lines(problems) == ["m.toml: pads[0].size_m: is missing; fix: add size_m = [0.1, 0.1, 0.1] to [[pads]]"]


def test_an_array_of_tables_refuses_a_single_table_and_non_table_items():
    _, problems = read('id = "m"\n[pads]\nname = "p"\n')
    assert lines(problems) == ["m.toml: pads: expected an array of tables, got a single table; fix: write [[pads]] "
                               "(two brackets) before each entry"]
    _, problems = read('id = "m"\npads = [1]\n')
    assert lines(problems) == ["m.toml: pads[0]: expected a table, got an integer 1; fix: write [[pads]] followed by "
                               "its keys"]


def test_every_problem_of_the_file_at_once_in_file_order_of_the_tables():
    _, problems = read('id = 1\nbogus = 2\nmode = "x"\n[limits]\nspeed = -1\n[[pads]]\nsize_m = [1, 1, 1]\n')
    assert [p.key for p in problems] == ["bogus", "id", "mode", "limits.speed", "pads[0].name"]


def test_a_builder_turns_each_table_into_the_callers_object_and_can_report():
    def pad(reader: TomlReader, keys: Pad, raw: dict, path: str) -> Any:
        if keys.size_m[0] > 1:
            reader.problem(f"{path}.size_m", "is too wide", "write at most 1 m")
            return INVALID
        return (path, keys.name)

    reader = TomlReader(builders={Pad: pad})
    doc = tomllib.loads('id = "m"\n[[pads]]\nname = "a"\nsize_m = [1, 1, 1]\n[[pads]]\nname = "b"\nsize_m = [1, 1, 1]\n')
    assert reader.table(doc, Machine, "", "").pads == [("pads[0]", "a"), ("pads[1]", "b")]
    reader = TomlReader(builders={Pad: pad})
    doc["pads"][1]["size_m"] = [2, 1, 1]
    assert reader.table(doc, Machine, "", "").pads == []  # the array failed: the default stays
    assert lines(reader.problems) == ["m.toml: pads[1].size_m: is too wide; fix: write at most 1 m"]


def test_type_names_and_toml_values():
    assert [type_name(t) for t in (int, float, str, bool, list[str], list[Pad], Pad, int | None)] == [
        "integer", "number", "string", "boolean", "list of strings", "array of tables", "table", "integer"]
    assert [toml_value(v) for v in (True, 3, 0.5, "a", [1, "b"], {"k": 1.0})] == [
        "true", "3", "0.5", '"a"', '[1, "b"]', "{k = 1.0}"]


def test_a_type_without_a_rule_is_a_programming_error():
    @dataclass
    class Odd:
        when: complex = 0j

    with pytest.raises(TypeError, match="no rule for the type"):
        TomlReader().table({"when": 1}, Odd, "", "")
