"""Loading a trained policy, and which one a command uses (`eval`, `simulate`, `render`, `report`, `sweep`).

    choice = choose_policy(run=None, checkpoint=None)   # --run / --checkpoint, newest ./runs, or the shipped one
    policy = choice.policy                              # LoadedPolicy: act(obs) -> actions, plus its recipe path
    recipe = eval_recipe(policy.recipe_path, overrides)  # the run's recipe with --set overrides

Modules: `loaded` (run folders, TorchScript exports, rsl-rl checkpoints), `source` (the choice),
`recipe` (the run's recipe, checked and overridden), `errors` (`PolicyError`).
"""
