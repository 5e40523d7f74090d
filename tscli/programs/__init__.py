"""Robot programs out of a simulation: FANUC `.LS`, ABB RAPID `.mod`, URScript `.script`.

    fmt = program_format(pack, "auto")               # the choice by vendor (`formats`)
    program = build_program(setup, controller, process, "planner")   # waypoints, speeds, zones (`build`)
    text = WRITERS[fmt](program)                      # one writer per format
    points = READERS[fmt](text)                       # one reader per format, from the documented syntax

A program's points are a subsample of the checked (retimed) joint path (`waypoints`): joint
interpolation between consecutive points stays within a stated TCP deviation of the path, every
target's row is kept, and the program's path is checked again by the simulation's one checker.
Speeds and zones come from the retimed trajectory and the targets (`moves`). Nothing here runs a
program on a vendor controller.
"""
