"""Which program format a robot takes: `simulate --program auto|fanuc|rapid|urscript|none`.

`auto` picks by the pack's `vendor` (case-insensitive): FANUC → fanuc (`.ls`), ABB → rapid
(`.mod`), Universal Robots (or UR) → urscript (`.script`); any other vendor gets no program, with
a note saying how to set one. An explicit format is refused for a robot of another vendor, and
fanuc for a FANUC pack without `j23_factor` (its joints could not be written in the controller's
convention, `tscli.programs.joints`).
"""

from __future__ import annotations

from tscli.errors import TaskspaceError

FORMATS = ("fanuc", "rapid", "urscript")
CHOICES = ("auto", *FORMATS, "none")
EXTENSIONS = {"fanuc": "ls", "rapid": "mod", "urscript": "script"}
VENDOR_FORMATS = {"fanuc": "fanuc", "abb": "rapid", "universal robots": "urscript", "ur": "urscript",
                  "universal_robots": "urscript"}
VENDOR_NAMES = {"fanuc": "FANUC", "rapid": "ABB", "urscript": "Universal Robots"}


class ProgramError(TaskspaceError):
    """A program cannot be written as asked (format, robot)."""


def vendor_format(vendor: str) -> str | None:
    """The format of a pack's vendor name, None for a vendor without one."""
    return VENDOR_FORMATS.get(" ".join(vendor.lower().split()))


def program_format(pack, requested: str) -> tuple[str | None, str | None]:
    """(format or None, a note when `auto` finds none) of one pack; ProgramError for an explicit
    format the pack cannot take, or an unknown choice."""
    if requested not in CHOICES:
        raise ProgramError(f"--program {requested}: unknown format; fix: one of {', '.join(CHOICES)}")
    if requested == "none":
        return None, None
    own = vendor_format(pack.vendor)
    fix_vendor = (f"set [robot] vendor in {pack.root / 'robot.toml'} (or import it with add-robot --vendor "
                  f"FANUC|ABB|\"Universal Robots\")")
    if requested == "auto":
        if own is None:
            return None, (f"{pack.id}: vendor {pack.vendor!r} has no program format, no program written; to get "
                          f"one, {fix_vendor}")
        if own == "fanuc" and pack.j23_factor is None:
            return None, (f"{pack.id}: FANUC pack without j23_factor, no program written; to get one, "
                          f"{J23_FIX.format(path=pack.root / 'robot.toml')}")
        return own, None
    if own != requested:
        raise ProgramError(f"--program {requested}: robot {pack.id}'s vendor is {pack.vendor!r}, not "
                           f"{VENDOR_NAMES[requested]!r}; fix: --program auto (each robot its "
                           f"vendor's format), or --robot with {VENDOR_NAMES[requested]} robots only, or "
                           f"{fix_vendor}")
    if requested == "fanuc" and pack.j23_factor is None:
        raise ProgramError(f"--program fanuc: robot {pack.id} has no j23_factor; fix: "
                           f"{J23_FIX.format(path=pack.root / 'robot.toml')}")
    return requested, None


J23_FIX = ("add j23_factor = 1, 0 or -1 to [robot] in {path} (FANUC's J2/J3 interaction: 1 when the "
           "controller's J3 = J3_urdf - J2_urdf, the ROS-Industrial driver's J23_factor for the model)")


def check_program_choice(packs, requested: str) -> dict[str, tuple[str | None, str | None]]:
    """`program_format` of every pack, keyed by id, before anything runs (ProgramError on the first
    that cannot take the format)."""
    return {pack.id: program_format(pack, requested) for pack in packs}
