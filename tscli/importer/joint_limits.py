"""MoveIt's `joint_limits.yaml` → per-joint velocity, acceleration and jerk limits for a pack.

    limits = read_joint_limits(path, pack_joint_names)
    limits.acceleration, limits.jerk, limits.velocity   # tuples in the pack's joint order, or None

The file is MoveIt's: a top-level `joint_limits` mapping, per joint name `has_velocity_limits` /
`max_velocity`, `has_acceleration_limits` / `max_acceleration`, `has_jerk_limits` / `max_jerk`
(other keys, such as positions, efforts and the scaling factors, are ignored; so are joints
that are not the pack's). ROS 1's `!degrees` tag is read (degrees → radians). A limit counts
when its `has_*_limits` is true, or when `max_*` is given and `has_*_limits` is absent. Every
pack joint must then have an acceleration limit; jerk limits must be given for every joint or
none; velocity limits, where given, replace the URDF's (as MoveIt does). Each problem raises
`PackError` with one line naming the file, the key and the fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from tscli.errors import PackError

KINDS = (("velocity", "max_velocity", "has_velocity_limits"),
         ("acceleration", "max_acceleration", "has_acceleration_limits"),
         ("jerk", "max_jerk", "has_jerk_limits"))


@dataclass(frozen=True)
class JointLimits:
    """Limits read from a joint_limits.yaml, in the pack's joint order.

    Attributes:
        acceleration: (n,) rad/s² (every joint has one).
        jerk: (n,) rad/s³, or None when the file gives none.
        velocity: (n,) rad/s replacing the URDF's where the file gives one (None entries keep
            the URDF's), or None when the file gives no velocity limit.
        source: "MoveIt joint_limits.yaml FILE" (for `joints.limits_source`).
    """

    acceleration: tuple[float, ...]
    jerk: tuple[float, ...] | None
    velocity: tuple[float | None, ...] | None
    source: str


def _loader():
    import yaml

    class Loader(yaml.SafeLoader):
        """yaml.SafeLoader plus ROS 1's `!degrees VALUE` (converted to radians)."""

    def degrees(loader, node):
        return math.radians(float(loader.construct_scalar(node)))

    Loader.add_constructor("!degrees", degrees)
    return Loader


def read_joint_limits(path: Path, joint_names: tuple[str, ...]) -> JointLimits:
    """The limits of `joint_names` in MoveIt's joint_limits.yaml at `path` (module docstring)."""
    import yaml

    path = Path(path)
    shown = f"--joint-limits {path}"
    try:
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=_loader())
    except FileNotFoundError:
        raise PackError(f"{shown}: file not found; fix: give MoveIt's config/joint_limits.yaml") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PackError(f"{shown}: cannot be read ({exc}); fix: give a YAML text file") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise PackError(f"{shown}: not valid YAML{at} ({getattr(exc, 'problem', None) or exc}); "
                        f"fix: correct the syntax there") from None
    table = doc.get("joint_limits") if isinstance(doc, dict) else None
    if not isinstance(table, dict):
        raise PackError(f"{shown}: no 'joint_limits' mapping at the top; fix: give MoveIt's joint_limits.yaml "
                        f"(joint_limits: {{JOINT: {{has_acceleration_limits: true, max_acceleration: 5.0}}}})")
    values: dict[str, list[float | None]] = {kind: [] for kind, _, _ in KINDS}
    for name in joint_names:
        entry = table.get(name)
        if entry is None:
            raise PackError(f"{shown}: joint_limits.{name}: missing; fix: add the pack's joint {name!r} with "
                            f"max_acceleration (the pack's joints: {', '.join(joint_names)})")
        if not isinstance(entry, dict):
            raise PackError(f"{shown}: joint_limits.{name}: expected a mapping of limits, got {entry!r}")
        for kind, key, flag in KINDS:
            values[kind].append(_limit(shown, name, entry, key, flag))
    missing = [n for n, a in zip(joint_names, values["acceleration"]) if a is None]
    if missing:
        raise PackError(f"{shown}: joint_limits.{missing[0]}: no acceleration limit (has_acceleration_limits false "
                        f"or max_acceleration missing); fix: set has_acceleration_limits: true and max_acceleration "
                        f"(rad/s^2) for every joint" + (f" ({len(missing)} joints lack one)" if len(missing) > 1 else ""))
    jerk = values["jerk"]
    if any(j is not None for j in jerk) and any(j is None for j in jerk):
        name = next(n for n, j in zip(joint_names, jerk) if j is None)
        raise PackError(f"{shown}: joint_limits.{name}: no jerk limit while other joints have one; fix: give "
                        f"has_jerk_limits: true and max_jerk for every joint, or for none")
    velocity = values["velocity"]
    return JointLimits(
        acceleration=tuple(values["acceleration"]),  # type: ignore[arg-type]
        jerk=tuple(jerk) if jerk and jerk[0] is not None else None,  # type: ignore[arg-type]
        velocity=tuple(velocity) if any(v is not None for v in velocity) else None,
        source=f"MoveIt joint_limits.yaml {path.name}",
    )


def _limit(shown: str, joint: str, entry: dict, key: str, flag: str) -> float | None:
    """One limit of one joint: its value (> 0), or None when the file gives none."""
    has = entry.get(flag)
    if has is not None and not isinstance(has, bool):
        raise PackError(f"{shown}: joint_limits.{joint}.{flag}: expected true or false, got {has!r}")
    if has is False:
        return None
    if key not in entry:
        if has:
            raise PackError(f"{shown}: joint_limits.{joint}.{key}: missing while {flag} is true; fix: add {key}, "
                            f"or set {flag}: false")
        return None
    value = entry[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise PackError(f"{shown}: joint_limits.{joint}.{key}: must be a number > 0, got {value!r}; fix: write the "
                        f"limit in SI units (rad/s, rad/s^2, rad/s^3), or set {flag}: false")
    return float(value)
