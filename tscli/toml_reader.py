"""A TOML table read into a dataclass from its fields and type hints, every problem as one line.

Recipes (`tscli.recipe.convert`), process files (`tscli.simulate.process`) and sweep files
(`tscli.sweep.spec`) describe their tables as dataclasses and read them with `TomlReader`:

    reader = TomlReader()
    keys = reader.table(doc, FileKeys, "", "")    # an instance, or INVALID
    reader.problems                               # [Problem(key, message, fix), ...]

What a field's type hint means in the file:

    bool, int, float, str            the TOML scalar (an integral float is taken for an int; a
                                     float must be finite)
    Literal["a", "b"]                one of those strings ("'c' is not a <noun>", did-you-mean)
    tuple[float, float, float]       a vector: exactly that many finite numbers, checked as a whole
    tuple[float, ...]                a vector of any length (joints), checked as a whole
    list[X], tuple[X, ...]           a list, each item checked as X ("key[i]")
    a dataclass                      a table, read by the same rules ("key.sub")
    list[a dataclass]                an array of tables ([[key]]), each item "key[i]"
    dict[str, Any], Any              any table / any value, unchecked
    X | None                         X, where None is the default (TOML has no null)

`key(...)` adds what a hint cannot say: the example shown in fixes, a lower bound
(`bound=">0"` or `">=0"`, numbers and vectors), `nonempty` strings, lists and vectors, and the noun
of a Literal. Every problem is a `Problem` (key path, what is wrong, the fix); the callers turn
them into their one-line-per-problem errors with the file name. A value that fails its check is
reported and left at the field's default; a table with a required field missing or invalid is
`INVALID`. A `builders` entry turns the dataclass read for one table into the caller's object
(checking what spans fields), so problems come out table by table.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import types
import typing
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Literal

INVALID: Any = object()
"""What a read returns after a problem that leaves no value (reported in `TomlReader.problems`)."""

_SCALARS = {int: "integer", float: "number", str: "string", bool: "boolean"}
_SAMPLES = {int: "1", float: "0.5", str: '"name"', bool: "true"}


@dataclass(frozen=True)
class Problem:
    """A single thing wrong with a TOML file.

    Attributes:
        key: dotted key path as written in the file ("ppo.learning_rate", "phases[1].until_step").
        message: what is wrong ("= -0.001 must be > 0").
        fix: what to write instead ("set a positive learning rate, e.g. 3e-4").
        inputs: the other keys a consistency check read ("env.num_envs" for the mini-batch
            split): where one of them failed its type check, the problem is a consequence of its
            default and is not reported.
    """

    key: str
    message: str
    fix: str
    inputs: tuple[str, ...] = ()

    def line(self, source: str, origin: str = "") -> str:
        """The one-line report: file (and the `--set` it came from), key, problem, fix."""
        where = f"{source} ({origin})" if origin else source
        return f"{where}: {self.key}: {self.message}; fix: {self.fix}"


def toml_value(value: Any) -> str:
    """One value as TOML: strings quoted, booleans lower-case, floats always with '.' or 'e'."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return json.dumps(str(value))


def article(noun: str) -> str:
    """ "integer" → "an integer", "list of strings" → "a list of strings"."""
    return ("an " if noun[:1] in "aeiou" else "a ") + noun


def did_you_mean(word: str, choices: typing.Iterable[str], cutoff: float = 0.6) -> str | None:
    """The choice closest to `word` (difflib), or None when none is close."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=cutoff)
    return close[0] if close else None


def value_kind(value: Any) -> str:
    """How a TOML value's type is named in messages ("integer", "table", ...)."""
    if isinstance(value, dict):
        return "table"
    if isinstance(value, list):
        return "list"
    return _SCALARS.get(type(value), type(value).__name__)


def is_table_type(hint: Any) -> bool:
    """Whether a field type is written as a TOML table (a nested dataclass)."""
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _optional(hint: Any) -> Any:
    """X for `X | None`, else the hint itself."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return hint


def _numbers(hint: Any) -> tuple[bool, int | None]:
    """(whether `hint` is a tuple of floats, checked as a whole; its fixed length or None)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple and args and all(a is float for a in args if a is not Ellipsis):
        return True, None if Ellipsis in args else len(args)
    return False, None


def type_name(hint: Any) -> str:
    """How a type is written in messages and docs: "integer", "number", "list of strings", ..."""
    hint = _optional(hint)
    if hint in _SCALARS:
        return _SCALARS[hint]
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return "string"
    if origin in (list, tuple):
        item = args[0]
        if is_table_type(item):
            return "array of tables"
        return f"list of {_SCALARS.get(item, str(item))}s"
    if is_table_type(hint) or origin is dict:
        return "table"
    return str(hint)


@lru_cache(maxsize=None)
def field_hints(cls: type) -> dict[str, Any]:
    """Resolved type hints of a dataclass's fields (resolved once per class; callers do not modify
    the dict)."""
    return typing.get_type_hints(cls)


def field_default(f: dataclasses.Field) -> Any:
    """A field's default value (a fresh one for factories), or `dataclasses.MISSING`."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return dataclasses.MISSING


def key(default: Any = dataclasses.MISSING, *, factory: Callable[[], Any] | None = None, example: str | None = None,
        bound: str = "", nonempty: bool = False, noun: str = "") -> Any:
    """A dataclass field with what its reader needs beyond the type hint.

    Args:
        default: the value when the key is left out (none: the key is required).
        factory: a default factory instead of `default`.
        example: the value shown in fixes ("[0.5, 0.0, 0.3]"); default: from the default or the type.
        bound: ">0" or ">=0": the number (each number of a number list) must be above / not below 0.
        nonempty: a string or list must not be empty.
        noun: what a Literal's value is ("motion": "'fly' is not a motion").
    """
    metadata = {"example": example, "bound": bound, "nonempty": nonempty, "noun": noun}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def example(name: str, hint: Any, default: Any = dataclasses.MISSING, meta: typing.Mapping[str, Any] | None = None
            ) -> str:
    """An example assignment `name = value`: the field's example, else its default, else one by type.
    `name` ending in "]" (a list item) gives the value alone."""
    given = (meta or {}).get("example")
    hint = _optional(hint)
    if given is not None:
        value = given
    elif default is dataclasses.MISSING or default is None or default == [] or default == ():
        args = typing.get_args(hint)
        if typing.get_origin(hint) is Literal:
            value = toml_value(args[0])
        else:
            value = _SAMPLES.get(hint) or (f"[{_SAMPLES.get(args[0], '1')}]" if args else "...")
    else:
        value = toml_value(default)
    return value if name.endswith("]") else f"{name} = {value}"


def field_example(cls: type, name: str) -> str:
    """`example` for the field `name` of the dataclass `cls` ("radius_m = 0.05")."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return example(name, field_hints(cls)[name], field_default(f), f.metadata)


def _leaf(path: str) -> str:
    return path.rsplit(".", 1)[-1]


def _where(header: str) -> str:
    return f"to {header}" if header else "at the top of the file"


class TomlReader:
    """Reads TOML values into dataclasses, recording every problem instead of raising.

    Args:
        missing: the message for a required key left out ("is required", "is missing").
        qualified: a did-you-mean names the key with its table ("ppo.learning_rate") rather than alone.
        elsewhere: (table, key) → the fix for an unknown key that is a key of another table, or None.
        moved: "table.key" → fix, for dataclass fields the file spells elsewhere: such a key is not
            read in that table and is reported as "is not a key of this table".
        builders: dataclass → build(reader, keys, raw, path): the caller's object from the dataclass
            read for one table (its raw TOML table and key path at hand, problems recorded on
            `reader`), or INVALID.

    Attributes:
        problems: every problem found, in the order found.
    """

    def __init__(self, *, missing: str = "is required", qualified: bool = False,
                 elsewhere: Callable[[str, str], str | None] | None = None, moved: dict[str, str] | None = None,
                 builders: dict[type, Callable[[TomlReader, Any, dict, str], Any]] | None = None) -> None:
        self.problems: list[Problem] = []
        self.missing_message = missing
        self.qualified = qualified
        self.elsewhere = elsewhere
        self.moved = moved or {}
        self.builders = builders or {}

    def problem(self, key_path: str, message: str, fix: str, inputs: tuple[str, ...] = ()) -> None:
        """Record one problem."""
        self.problems.append(Problem(key_path, message, fix, inputs))

    def missing(self, key_path: str, assignment: str, header: str) -> None:
        """Record a required key left out: `assignment` ("name = ...") is added to the table `header`."""
        self.problem(key_path, self.missing_message, f"add {assignment} {_where(header)}")

    def unknown(self, key_path: str, name: str, table: str, valid: typing.Sequence[str],
                message: str = "unknown key") -> None:
        """Record a key that is not one of `valid`, with the closest valid key, the table where it
        belongs (`elsewhere`), or the valid keys as the fix."""
        close = did_you_mean(name, valid)
        if close is None:  # an abbreviation spelled out: [enviroment] for [env]
            close = next((v for v in valid if len(v) >= 3 and name.lower().startswith(v)), None)
        if close is not None:
            prefix = f"{table}." if self.qualified and table else ""
            fix = f"did you mean '{prefix}{close}'?"
        else:
            fix = (self.elsewhere(table, name) if self.elsewhere else None) or (
                f"remove it; valid keys{f' in [{table}]' if table else ''}: {', '.join(valid)}")
        self.problem(key_path, message, fix)

    def fields(self, cls: type, table: str) -> list[tuple[dataclasses.Field, Any]]:
        """The (field, hint) pairs a table of `cls` may set: all but the moved ones."""
        hints = field_hints(cls)
        return [(f, hints[f.name]) for f in dataclasses.fields(cls) if f"{table}.{f.name}" not in self.moved]

    def table(self, raw: Any, cls: type, path: str, table: str, header: str | None = None) -> Any:
        """An instance of the dataclass `cls` from a TOML table (through `builders[cls]` if set).

        Args:
            raw: the TOML value found for the table.
            table: the table's name ("env.obstacles", "targets"), for moved keys and messages.
            path: the key path in messages ("env.obstacles", "targets[2]"; "" for the file itself).
            header: how the table is written ("[env.obstacles]", "[[targets]]", "" for the top);
                default "[table]" ("" for the top).
        """
        if header is None:
            header = f"[{table}]" if table else ""
        if not isinstance(raw, dict):
            return self._not_a_table(raw, path, header)
        fields = self.fields(cls, table)
        names = [f.name for f, _ in fields]
        for name in raw:
            key_path = f"{path}.{name}" if path else name
            if f"{table}.{name}" in self.moved:
                self.problem(key_path, "is not a key of this table", self.moved[f"{table}.{name}"])
            elif name not in names:
                self.unknown(key_path, name, table, names)
        values: dict[str, Any] = {}
        complete = True
        for f, hint in fields:
            key_path = f"{path}.{f.name}" if path else f.name
            default = field_default(f)
            if f.name not in raw:
                if default is dataclasses.MISSING:
                    self.missing(key_path, example(f.name, hint, default, f.metadata), header)
                    complete = False
                continue
            sub = f"{table}.{f.name}" if table else f.name
            value = self.value(raw[f.name], hint, key_path, sub, default, f.metadata)
            if value is not INVALID:
                values[f.name] = value
            elif default is dataclasses.MISSING:
                complete = False
        if not complete:
            return INVALID
        keys = cls(**values)
        build = self.builders.get(cls)
        return build(self, keys, raw, path) if build else keys

    def _not_a_table(self, raw: Any, path: str, header: str) -> Any:
        self.problem(path, f"expected a table, got {article(value_kind(raw))} {toml_value(raw)}",
                     f"write {header} followed by its keys" if header.startswith("[[") else
                     f"write {header} as a table of keys")
        return INVALID

    def value(self, raw: Any, hint: Any, path: str, table: str = "", default: Any = dataclasses.MISSING,
              meta: typing.Mapping[str, Any] | None = None) -> Any:
        """A TOML value checked (and converted) against a type hint, or INVALID after a problem.

        `table` names a table or array of tables the value fills (for nested dataclasses).
        """
        meta = meta or {}
        hint = _optional(hint)
        leaf = _leaf(path)

        def wrong(want: str) -> Any:
            self.problem(path, f"expected {article(want)}, got {article(value_kind(raw))} {toml_value(raw)}",
                         f"write {article(want)}, e.g. {example(leaf, hint, default, meta)}")
            return INVALID

        if hint is Any:
            return raw
        if is_table_type(hint):
            return self.table(raw, hint, path, table)
        origin, args = typing.get_origin(hint), typing.get_args(hint)
        if origin is dict:
            return dict(raw) if isinstance(raw, dict) else self._not_a_table(raw, path, f"[{table or path}]")
        numbers, length = _numbers(hint)
        if numbers:
            return self._numbers(raw, length, path, hint, default, meta)
        if origin is Literal:
            if not isinstance(raw, str):
                return wrong("string")
            if raw not in args:
                close = did_you_mean(raw, args, cutoff=0.5)
                self.problem(path, f"'{raw}' is not {article(meta.get('noun') or 'valid value')}",
                             f"did you mean '{close}'?" if close else
                             f"write {leaf} = {toml_value(args[0])}" if len(args) == 1 else
                             f"write one of {', '.join(args)}")
                return INVALID
            return raw
        if origin in (list, tuple):
            if is_table_type(args[0]):
                return self.tables(raw, args[0], path, table)
            if not isinstance(raw, list):
                return wrong(type_name(hint))
            items = [self.value(item, args[0], f"{path}[{i}]") for i, item in enumerate(raw)]
            if INVALID in items:
                return INVALID
            if meta.get("nonempty") and not items:
                return wrong(f"non-empty {type_name(hint)}")
            return tuple(items) if origin is tuple else items
        return self._scalar(raw, hint, path, wrong, default, meta)

    def _scalar(self, raw: Any, hint: Any, path: str, wrong: Callable[[str], Any], default: Any,
                meta: typing.Mapping[str, Any]) -> Any:
        if hint is bool:
            return raw if isinstance(raw, bool) else wrong("boolean")
        if hint is str:
            if meta.get("nonempty") and not (isinstance(raw, str) and raw.strip()):
                if isinstance(raw, str):
                    self.problem(path, "expected a non-empty string, got an empty string",
                                 f"write {example(_leaf(path), hint, default, meta)}")
                    return INVALID
                return wrong("non-empty string")
            return raw if isinstance(raw, str) else wrong("string")
        if hint is int:
            if isinstance(raw, bool) or not isinstance(raw, (int, float)):
                return wrong("integer")
            if isinstance(raw, float) and not (raw.is_integer() and abs(raw) < 2**53):
                return wrong("integer")
            return self._bounded(int(raw), raw, path, hint, default, meta)
        if hint is float:
            if isinstance(raw, bool) or not isinstance(raw, (int, float)):
                return wrong("number")
            if not math.isfinite(raw):
                self.problem(path, f"= {toml_value(raw)} is not a finite number",
                             f"write a finite number, e.g. {example(_leaf(path), hint, default, meta)}")
                return INVALID
            return self._bounded(float(raw), raw, path, hint, default, meta)
        raise TypeError(f"TomlReader has no rule for the type {hint!r} at {path}")

    def _bounded(self, value: float, raw: Any, path: str, hint: Any, default: Any,
                 meta: typing.Mapping[str, Any]) -> Any:
        """`value` (read from `raw`) if it keeps meta["bound"], else INVALID after a problem."""
        bound = meta.get("bound")
        if (bound == ">0" and value <= 0) or (bound == ">=0" and value < 0):
            self.problem(path, f"= {toml_value(raw)} must be {bound[:-1]} {bound[-1]}",
                         f"write {example(_leaf(path), hint, default, meta)}")
            return INVALID
        return value

    def _numbers(self, raw: Any, length: int | None, path: str, hint: Any, default: Any,
                 meta: typing.Mapping[str, Any]) -> Any:
        """A vector: a list of finite numbers (`length` of them if set), bounded by meta["bound"],
        checked as a whole; a tuple of floats."""
        bound = meta.get("bound", "")
        positive = {">0": "positive ", ">=0": "non-negative "}.get(bound, "")
        if length is not None:
            what = f"{length} {positive}finite numbers"
        else:
            what = f"a {'non-empty ' if meta.get('nonempty') else ''}list of {positive}finite numbers"
        ok = (isinstance(raw, list) and (length is None or len(raw) == length)
              and (bool(raw) or not meta.get("nonempty"))
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in raw)
              and (bound != ">0" or all(v > 0 for v in raw)) and (bound != ">=0" or all(v >= 0 for v in raw)))
        if not ok:
            self.problem(path, f"must be {what}, got {toml_value(raw)}",
                         f"write {example(_leaf(path), hint, default, meta)}")
            return INVALID
        return tuple(float(v) for v in raw)

    def tables(self, raw: Any, cls: type, path: str, table: str) -> Any:
        """A list of `cls` from an array of tables (`[[table]]`), or INVALID if any item is bad."""
        header = f"[[{table}]]"
        if not isinstance(raw, list):
            got = "a single table" if isinstance(raw, dict) else f"{article(value_kind(raw))} {toml_value(raw)}"
            self.problem(path, f"expected an array of tables, got {got}",
                         f"write {header} (two brackets) before each entry")
            return INVALID
        items = [self.table(item, cls, f"{path}[{i}]", table, header) for i, item in enumerate(raw)]
        return INVALID if any(item is INVALID for item in items) else items
