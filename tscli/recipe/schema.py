"""The recipe's own tables ([run], [ppo]) and the `Recipe` that bundles them with the env config.

The env tables ([env], [env.*], [reward], [[phases]]) are `tscli.env.config.EnvConfig` and its
nested dataclasses, unchanged; `tscli.recipe.layout` says which recipe table fills which field.
Defaults here are the defaults of a recipe that leaves the key out (`docs/recipes.md`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from tscli.env.config import EnvConfig
from tscli.runtime.config import EvalConfig

ACTIVATIONS = ("elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish",
               "mish", "identity")
"""Activation names that rsl-rl's `resolve_nn_activation` knows."""

SCHEDULES = ("fixed", "adaptive", "linear")
"""Learning-rate schedules: rsl-rl's constant and KL-adaptive ones, and a linear decay from
`learning_rate` to `final_learning_rate` over the run (ML-Agents' default, applied by our
trainer before each update; rsl-rl runs it as "fixed")."""


@dataclass
class RunConfig:
    """Bookkeeping of one training run.

    Attributes:
        name: run label; the run folder is `<output_dir>/<name>-<time>/`. Empty means the recipe
            file's stem (`paper` for `recipes/paper.toml`).
        seed: seeds Python, numpy, torch and the env before anything is built.
        output_dir: folder that holds run folders, relative to the working directory.
        device: torch device of the actor, critic and PPO update ("cpu", "cuda", "cuda:N"); the
            env always runs on the CPU.
        torch_threads: `torch.set_num_threads` value; 0 leaves torch's default.
        log_interval: iterations between console progress updates (metrics.jsonl gets every one).
        init_checkpoint: an rsl-rl checkpoint (`RUN/checkpoints/model_<i>.pt` or `latest.pt`,
            relative to the working directory) whose actor and critic, observation normalizers
            and action noise included, the run starts from (fine-tuning); the optimizer, the step
            count and the phases start afresh. Its networks and observations must be this
            recipe's. Empty: from scratch.
    """

    name: str = ""
    seed: int = 0
    output_dir: str = "runs"
    device: str = "cpu"
    torch_threads: int = 1
    log_interval: int = 1
    init_checkpoint: str = ""


@dataclass
class PPOConfig:
    """rsl-rl PPO, actor and critic (names follow rsl-rl's own keys where one exists).

    Attributes:
        num_steps_per_env: rollout length per env per iteration; one iteration collects
            `num_envs × num_steps_per_env` samples (the ML-Agents "buffer").
        num_learning_epochs: passes over the rollout per iteration.
        num_mini_batches: mini-batches per epoch; must divide `num_envs × num_steps_per_env`.
        learning_rate: Adam step size (initial value for the adaptive schedule).
        schedule: "fixed" (constant), "adaptive" (KL-driven) or "linear" (decays to
            `final_learning_rate` at the last iteration).
        final_learning_rate: the linear schedule's rate at the end of the run.
        desired_kl: target KL of the adaptive schedule.
        clip_param: PPO ratio clipping ε.
        gamma: discount factor γ.
        lam: GAE λ.
        entropy_coef: weight of the entropy bonus.
        value_loss_coef: weight of the value loss.
        use_clipped_value_loss: clip the value update like the policy ratio.
        max_grad_norm: gradient-norm clipping of actor and critic.
        actor_hidden_dims: hidden layer widths of the actor MLP.
        critic_hidden_dims: hidden layer widths of the critic MLP.
        activation: hidden activation of both MLPs (one of `ACTIVATIONS`).
        init_noise_std: initial std of the Gaussian action noise (actions are in [-1, 1]).
        init_noise_std_rotation_scale: the three rotation actions (droll, dpitch, dyaw) start at
            `init_noise_std` × this, the translations at `init_noise_std`: with 0.6 m but 20° per
            step at action ±1, equal noise in action units is 10× coarser in translation than
            relative to a 1 cm / 5° tolerance in rotation.
        obs_normalization: running mean/std normalization of observations in actor and critic.
        save_interval: iterations between checkpoints.
    """

    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    final_learning_rate: float = 1e-5
    desired_kl: float = 0.01
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.005
    value_loss_coef: float = 1.0
    use_clipped_value_loss: bool = True
    max_grad_norm: float = 1.0
    actor_hidden_dims: list[int] = field(default_factory=lambda: [128, 128])
    critic_hidden_dims: list[int] = field(default_factory=lambda: [128, 128])
    activation: str = "elu"
    init_noise_std: float = 1.0
    init_noise_std_rotation_scale: float = 1.0
    obs_normalization: bool = True
    save_interval: int = 50


@dataclass
class Recipe:
    """A whole, validated recipe.

    Attributes:
        run: [run] table.
        env: [env] with its sub-tables, [reward] (as `env.reward`) and [[phases]] (as
            `env.phases`); `env.seed` is always `run.seed`.
        ppo: [ppo] table.
        eval: [eval] table: the runtime layers of `taskspace eval` and `render` (not of training).
    """

    run: RunConfig = field(default_factory=RunConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    @property
    def total_steps(self) -> int:
        """Env steps of the whole run, all envs together: the last phase's `until_step`."""
        return self.env.phases[-1].until_step

    @property
    def steps_per_iteration(self) -> int:
        """Samples collected per PPO iteration: `num_envs × num_steps_per_env`."""
        return self.env.num_envs * self.ppo.num_steps_per_env

    @property
    def num_iterations(self) -> int:
        """PPO iterations needed to reach `total_steps` (the last one may overshoot it)."""
        return math.ceil(self.total_steps / self.steps_per_iteration)

    @property
    def mini_batch_size(self) -> int:
        """Samples per gradient step: `steps_per_iteration / num_mini_batches`."""
        return self.steps_per_iteration // self.ppo.num_mini_batches
