"""One evaluation episode as an animated GIF (`taskspace render`).

The episode is the first episode of a one-env evaluation with the given seed (the same scene
`taskspace eval --episodes 1 --seed S` scores), recorded step by step and replayed in PyBullet.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tscli.eval.errors import EvalError
from tscli.output_paths import OutputPathError, check_output_file
from tscli.policy.loaded import LoadedPolicy
from tscli.policy.recipe import eval_recipe
from tscli.eval.runner import evaluate_robot
from tscli.eval.settings import EvalSettings
from tscli.eval.trajectory import EpisodeTrajectory
from tscli.pybullet.replay import EpisodeReplay
from tscli.robots.registry import Registry
from tscli.pybullet.errors import SimError
from tscli.pybullet.render import check_image_size, write_gif


@dataclass
class RenderResult:
    """What `render_episode_gif` wrote.

    Attributes:
        path: the GIF.
        frames: frames in it.
        trajectory: the recorded episode (with its outcome).
        metrics: the one-episode eval metrics.
    """

    path: Path
    frames: int
    trajectory: EpisodeTrajectory
    metrics: dict


def check_gif_path(out: Path, force: bool) -> Path:
    """`out` if a GIF may be written there (OutputPathError naming the path if not: a folder, an existing
    file without force, not .gif, a folder that cannot be written)."""
    out = Path(out)
    if not out.is_dir() and out.suffix.lower() != ".gif":
        raise OutputPathError(f"-o {out}: the output must be a .gif file; fix: -o {out.with_suffix('.gif')}")
    return check_output_file(out, "-o", force, example="episode.gif")


def parse_size(text: str) -> tuple[int, int]:
    """(width, height) of a `--size WxH` value; SimError naming it when it is not two integers,
    or a side lies outside the sizes a snapshot renders (`tscli.pybullet.render.check_image_size`)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SimError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 480x360") from None
    check_image_size(width, height, "--size")
    return width, height


def render_episode_gif(policy: LoadedPolicy, robot_id: str, registry: Registry, out: Path, seed: int,
                       overrides: list[str] = (), force: bool = False, width: int = 480, height: int = 360,
                       fps: float = 10.0, every: int = 1) -> RenderResult:
    """Run one seeded episode of `robot_id`, replay it in PyBullet and write an animated GIF to `out`.

    Args:
        every: keep every this-many-th step as a frame (the start and end frames are always kept).
    """
    out = check_gif_path(out, force)
    check_image_size(width, height, "frame size")  # before the episode runs
    if every < 1:
        raise EvalError(f"--every must be at least 1, got {every}")
    pack = registry.get(robot_id)
    recipe = eval_recipe(policy.recipe_path, overrides)
    label = str(policy.recipe_path) if policy.recipe_path else "<recipe defaults>"
    result = evaluate_robot(policy, recipe, pack, EvalSettings(episodes=1, seed=seed, overrides=list(overrides),
                                                               record_episodes=1), label)
    if not result.trajectories:
        raise EvalError(f"{robot_id}: the episode was not recorded")
    traj = result.trajectories[0]
    steps = sorted(set(range(0, traj.steps + 1, every)) | {traj.steps})
    with EpisodeReplay(pack, recipe.env, width, height) as replay:
        frames = replay.frames(traj, steps, label=f"{robot_id}  ")
    hold = [frames[-1]] * max(1, int(fps))  # rest on the last frame for about a second
    write_gif(frames + hold, out, fps=fps)
    return RenderResult(path=out, frames=len(frames), trajectory=traj, metrics=result.metrics)
