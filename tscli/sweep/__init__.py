"""`taskspace sweep`: a grid of trainings over recipe keys on Ray Tune, each scored by an eval.

    spec = load_sweep("sweeps/lr.toml")               # tscli.sweep.spec: the file, checked
    sweep_dir = new_sweep_dir(spec, Path("sweeps"))  # tscli.sweep.tune_run
    plan = prepare(spec, sweep_dir)                  # every trial's recipe validated first
    outcome = run_sweep(plan)                         # Ray Tune; resume_sweep(load_plan(dir))
    write_results(plan, outcome.wall_time_s)          # tscli.sweep.results

Ray is imported only when a sweep runs (`tscli.sweep.tune_run`, `tscli.sweep.trial.run_trial`).
"""
