"""Process simulation (`taskspace simulate`): a user's cell and sequence of tool targets, driven on
each of their robots by three controllers, with the trajectories checked and compared.

    model.py          the process model: `Process`, `Target`, `ObstacleEntry`, `RobotPlacement`, `ToolSpec`
    process.py        the process file (TOML) → `Process`, with one-line errors
    moveit_scene.py   MoveIt `.scene` text files → obstacle entries
    moveit_yaml.py    MoveIt PlanningScene / MotionPlanRequest YAML → obstacle entries, start and goal
    cell.py           obstacle entries (meshes as enclosing boxes, `tscli.collision.mesh_boxes`) → `Obstacles`
                      in a robot's base frame
    tool.py           the `[tool]` table → TCP offset and tool collision geometry
    setup.py          one robot placed in the cell (`RobotSetup`): base frame, floor, tool, targets
    targets.py        per target: IK solutions, `unreachable` / `no_collision_free_ik`
    planner.py        OMPL RRT-Connect in joint space with the project's feasibility check
    cell_env.py       the policy controller and the reach env holding robots in a cell that it steps
    controllers.py    policy / joint_path / planner: start joints + targets → joint rows per step
    trajectory.py     one checker for every controller's rows: collisions, clearance, cycle time
                      from the joint velocity limits, path length; the CSV
    runner.py         robots × controllers → `SimulationResult` (the JSON document)
    place.py          `--place`: the reachability map over base positions
    outputs.py        OUT/ written atomically: CSVs, results.json, report
    report.py         report.md: robot-fit table, charts (PyBullet renders, GIFs: `tscli.pybullet.cell_snapshots`)
"""
