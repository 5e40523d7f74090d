"""Robot programs out of a simulation: FANUC `.LS`, ABB RAPID `.mod`, URScript `.script`.

    fmt, note = program_format(pack, "auto")          # the choice by vendor (`formats`)
    program, check = build_program(setup, result, process, "planner")  # points, speeds, zones, re-check (`build`)
    text = WRITERS[fmt](program)                      # one writer per format (`write`: fanuc, rapid, urscript)
    read = read_fanuc(text)                           # one reader per format (`readers`), from the documented syntax

A program's points are a subsample of the checked (retimed) joint path (`waypoints`): joint
interpolation between consecutive points stays within a stated TCP deviation of the path, every
target's row is kept, and the program's path is checked again by the simulation's one checker.
Speeds and zones come from the retimed trajectory and the targets (`moves`). Nothing here runs a
program on a vendor controller.
"""
