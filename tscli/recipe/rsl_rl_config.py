"""Recipe → the train_cfg dict of rsl-rl 5.x `OnPolicyRunner(env, train_cfg, log_dir, device)`.

rsl-rl 5.x wants separate `actor` and `critic` model entries, an `algorithm` entry, `obs_groups`
and the runner keys `num_steps_per_env` and `save_interval` (no `policy` or
`empirical_normalization` keys: those are rsl-rl 2.x–3.x). The env (through `tscli.train.vec_env`) gives a TensorDict
with one observation group, "policy", which both actor and critic read.
"""

from __future__ import annotations

from typing import Any

from tscli.recipe.schema import Recipe

OBS_GROUP = "policy"
"""The observation group the env returns and both networks read."""


def to_rsl_rl_config(recipe: Recipe) -> dict[str, Any]:
    """A fresh rsl-rl 5.x runner config for a validated recipe (the runner mutates what it gets).

    The actor's Gaussian noise starts at `ppo.init_noise_std` and is learned ("scalar" std);
    the optimizer is Adam; advantages are normalized over the whole rollout (rsl-rl's default).
    """
    ppo = recipe.ppo
    return {
        "run_name": recipe.run.name,
        "num_steps_per_env": ppo.num_steps_per_env,
        "save_interval": ppo.save_interval,
        "obs_groups": {"actor": [OBS_GROUP], "critic": [OBS_GROUP]},
        "logger": "tensorboard",
        "check_for_nan": True,
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": list(ppo.actor_hidden_dims),
            "activation": ppo.activation,
            "obs_normalization": ppo.obs_normalization,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": ppo.init_noise_std,
                "std_type": "scalar",
            },
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": list(ppo.critic_hidden_dims),
            "activation": ppo.activation,
            "obs_normalization": ppo.obs_normalization,
        },
        "algorithm": {
            "class_name": "PPO",
            "learning_rate": ppo.learning_rate,
            "schedule": "fixed" if ppo.schedule == "linear" else ppo.schedule,
            "desired_kl": ppo.desired_kl,
            "num_learning_epochs": ppo.num_learning_epochs,
            "num_mini_batches": ppo.num_mini_batches,
            "clip_param": ppo.clip_param,
            "gamma": ppo.gamma,
            "lam": ppo.lam,
            "entropy_coef": ppo.entropy_coef,
            "value_loss_coef": ppo.value_loss_coef,
            "use_clipped_value_loss": ppo.use_clipped_value_loss,
            "max_grad_norm": ppo.max_grad_norm,
            "optimizer": "adam",
            "normalize_advantage_per_mini_batch": False,
        },
    }
