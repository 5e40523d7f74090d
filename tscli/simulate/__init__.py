"""Process simulation (`taskspace simulate`): a user's cell and sequence of tool targets, driven on
each of their robots by three controllers, with the trajectories checked and compared.

    process.py        the process file (TOML) → `Process`, with one-line errors
    moveit_scene.py   MoveIt `.scene` text files → obstacle entries
    cell.py           obstacle entries (meshes made conservative primitives) → `Obstacles` in a
                      robot's base frame
    tool.py           the `[tool]` table → TCP offset and tool collision geometry
    targets.py        per target: IK solutions, `unreachable` / `no_collision_free_ik`
    planner.py        OMPL RRT-Connect in joint space with the project's feasibility check
    controllers.py    policy / joint_path / planner: start joints + targets → joint trajectory
    trajectory.py     one checker for every controller's trajectory: collisions, clearance, cycle
                      time from the joint velocity limits, path length; the CSV
    runner.py         robots × controllers → `SimulationResult` (the JSON)
"""
