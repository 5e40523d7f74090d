"""Load a trained policy for evaluation: from a run folder's export or from a checkpoint file.

Sources:
    run folder            RUN/export/policy.pt (TorchScript, obs (B, D) → action mean (B, 6));
                          env settings from RUN/recipe.toml.
    TorchScript file      any `.pt` written by `torch.jit.save` (e.g. RUN/export/policy.pt);
                          env settings from the recipe.toml of the run folder it sits in, if any.
    rsl-rl checkpoint     RUN/checkpoints/model_<i>.pt or latest.pt: the actor is rebuilt with
                          rsl-rl's `MLPModel` from RUN/recipe.toml's [ppo] layout, its
                          `actor_state_dict` loaded, and made deterministic with `as_jit()`
                          (the same module the export holds).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch

from tscli.env.reach_env import NUM_ACTIONS
from tscli.policy.errors import PolicyError
from tscli.train.run_folder import CHECKPOINT_DIR, EXPORT_DIR, LATEST_CHECKPOINT, RECIPE_FILE, RUN_FILE, read_json_object

POLICY_FILE = f"{EXPORT_DIR}/policy.pt"
POLICY_META_FILE = f"{EXPORT_DIR}/policy.json"
RUN_FILES_FOR_EVAL = (RECIPE_FILE, RUN_FILE, POLICY_FILE)
"""Files a run folder needs before its policy can be evaluated."""


@dataclass
class LoadedPolicy:
    """A deterministic policy and where it came from.

    Attributes:
        module: callable obs (B, D) float32 → action mean (B, A).
        observation_dim: D, as the policy expects it (None if it cannot be read from the weights).
        action_dim: A.
        source: the file the weights were read from.
        kind: "torchscript" or "rsl-rl checkpoint".
        run_dir: the run folder the file belongs to, or None.
        recipe_path: the recipe.toml that gives the env settings, or None (recipe defaults).
        trained_steps: total env steps of training when the weights were saved (selects the
            action-scaling phase at evaluation), or None: the recipe's last phase.
        robots_trained: robots of the training run, if known.
        observation_terms: observation term names the policy was exported with (policy.json), if known.
    """

    module: Callable[[torch.Tensor], torch.Tensor]
    observation_dim: int | None
    action_dim: int | None
    source: Path
    kind: str
    run_dir: Path | None = None
    recipe_path: Path | None = None
    trained_steps: int | None = None
    robots_trained: tuple[str, ...] = ()
    observation_terms: tuple[str, ...] = ()

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic actions (B, A) for observations (B, D)."""
        return self.module(obs)


def newest_checkpoint(run_dir: Path) -> Path | None:
    """RUN/checkpoints/latest.pt, else the model_<i>.pt with the largest i, else None."""
    ckpt_dir = Path(run_dir) / CHECKPOINT_DIR
    if (ckpt_dir / LATEST_CHECKPOINT).is_file():
        return ckpt_dir / LATEST_CHECKPOINT
    models = sorted(ckpt_dir.glob("model_*.pt"), key=lambda p: (_iteration(p), p.name)) if ckpt_dir.is_dir() else []
    return models[-1] if models else None


def _iteration(path: Path) -> int:
    digits = path.stem.removeprefix("model_")
    return int(digits) if digits.isdigit() else -1


def checkpoint_hint(run_dir: Path) -> str:
    """What to do with a run folder that has no export: resume it, evaluate a checkpoint that
    exists, or (with no checkpoint at all) train again. Names only files that exist."""
    run_dir = Path(run_dir)
    ckpt = newest_checkpoint(run_dir)
    if ckpt is not None and ckpt.name == LATEST_CHECKPOINT:
        return (f"the run has not finished (the export is written at the end); fix: finish it with "
                f"taskspace train --resume {run_dir}, or pass --checkpoint {ckpt}")
    if ckpt is not None:
        return (f"the run has not finished and has no {CHECKPOINT_DIR}/{LATEST_CHECKPOINT} to resume from; "
                f"fix: pass --checkpoint {ckpt}")
    return (f"the run has no checkpoints either (nothing in {run_dir / CHECKPOINT_DIR}); fix: train it again "
            f"with taskspace train {run_dir / RECIPE_FILE}")


def check_run_folder(run_dir: Path, needed: tuple[str, ...] = RUN_FILES_FOR_EVAL) -> None:
    """Raise PolicyError naming the first missing file of `needed` in run folder `run_dir`."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        what = "is a file, not a run folder" if run_dir.exists() else "no such run folder"
        raise PolicyError(f"{run_dir}: {what}; fix: pass a folder under runs/ (taskspace train writes them)")
    for name in needed:
        if not (run_dir / name).is_file():
            hint = (checkpoint_hint(run_dir) if name.startswith(EXPORT_DIR)
                    else "fix: pass a complete run folder (runs/<name>-<time>/)")
            raise PolicyError(f"run folder {run_dir} is incomplete: {name} is missing; {hint}")


def is_torchscript(path: Path) -> bool:
    """Whether `path` is a TorchScript archive (it holds a code/ folder), not a pickled checkpoint."""
    try:
        with zipfile.ZipFile(path) as zf:
            return any("/code/" in name for name in zf.namelist())
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError):
        return False


def run_folder_of(path: Path) -> Path | None:
    """The run folder a file inside export/ or checkpoints/ belongs to (one holding recipe.toml), or None."""
    parent = path.resolve().parent
    for folder in (parent, parent.parent):
        if (folder / RECIPE_FILE).is_file():
            return folder
    return None


def _dims_from_state(state: dict) -> tuple[int | None, int | None]:
    """(D, A) from the first and last 2-D weight matrices of an MLP state dict."""
    weights = [v for k, v in state.items() if k.endswith("weight") and getattr(v, "ndim", 0) == 2]
    if not weights:
        return None, None
    return int(weights[0].shape[1]), int(weights[-1].shape[0])


def _read_meta(run_dir: Path | None) -> dict:
    """export/policy.json of a run folder ({} when there is none); PolicyError if it is unreadable."""
    if run_dir is None or not (run_dir / POLICY_META_FILE).is_file():
        return {}
    path = run_dir / POLICY_META_FILE
    fix = "fix: restore it, or delete it (eval then takes the sizes from the weights)"
    meta = read_json_object(path, fix, PolicyError)
    for key in ("observation_dim", "action_dim"):
        if key in meta and (not isinstance(meta[key], int) or isinstance(meta[key], bool) or meta[key] < 1):
            raise PolicyError(f"{path}: {key} = {meta[key]!r} is not a positive integer; {fix}")
    for key in ("robots_trained", "observation_terms"):
        if key in meta and not (isinstance(meta[key], list) and all(isinstance(v, str) for v in meta[key])):
            raise PolicyError(f"{path}: {key} must be a list of strings, got {meta[key]!r}; {fix}")
    return meta


ACCEPTED = ("a TorchScript export (RUN/export/policy.pt) or an rsl-rl checkpoint "
            "(RUN/checkpoints/model_<i>.pt or latest.pt)")
"""The policy files every command that loads one (eval, render, simulate, report) accepts, for error messages."""


def _first_sentence(exc: BaseException) -> str:
    """The first sentence of an exception's text (torch appends paragraphs of advice), at most 160 characters."""
    text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    text = text.split(". ")[0].rstrip(".")
    return text if len(text) <= 160 else text[:157] + "..."


def _unreadable(path: Path, why: str) -> PolicyError:
    """The error for a policy file that is neither format: what is accepted, what to pass instead."""
    run_dir = run_folder_of(path)
    export = run_dir / POLICY_FILE if run_dir is not None else None
    if export is not None and export.resolve() == path.resolve():  # the run's own export is damaged
        ckpt = newest_checkpoint(run_dir)
        instead = (f"restore it, or evaluate a checkpoint of the run: --checkpoint {ckpt}" if ckpt is not None
                   else "restore it from a backup, or train the run again")
    elif export is not None and export.is_file():
        instead = f"pass --run {run_dir} (its export) or --checkpoint {export}"
    else:
        instead = "pass RUN/export/policy.pt of the run that trained it"
    return PolicyError(f"{path}: {why}; the policy must be {ACCEPTED}; fix: {instead}")


def load_torchscript(path: Path, run_dir: Path | None = None) -> LoadedPolicy:
    """A TorchScript export; dims from the weights (checked against export/policy.json when present)."""
    path = Path(path)
    try:
        module = torch.jit.load(str(path), map_location="cpu").eval()
    except Exception as exc:  # noqa: BLE001 - torch raises RuntimeError, ValueError, OSError, ... on a bad file
        raise _unreadable(path, f"not a loadable TorchScript policy, truncated or corrupt? ({_first_sentence(exc)})") from None
    obs_dim, act_dim = _dims_from_state(module.state_dict())
    run_dir = run_dir if run_dir is not None else run_folder_of(path)
    meta = _read_meta(run_dir) if run_dir is not None and path.resolve() == (run_dir / POLICY_FILE).resolve() else {}
    if meta and obs_dim is not None and int(meta.get("observation_dim", obs_dim)) != obs_dim:
        raise PolicyError(f"{path}: weights take observations of size {obs_dim} but {run_dir / POLICY_META_FILE} "
                        f"says {meta['observation_dim']}; fix: re-export the run")
    return LoadedPolicy(module=module, observation_dim=obs_dim if obs_dim is not None else meta.get("observation_dim"),
                        action_dim=act_dim if act_dim is not None else meta.get("action_dim"), source=path,
                        kind="torchscript", run_dir=run_dir,
                        recipe_path=run_dir / RECIPE_FILE if run_dir is not None else None,
                        robots_trained=tuple(meta.get("robots_trained", ())),
                        observation_terms=tuple(meta.get("observation_terms", ())))


def load_rsl_rl_checkpoint(path: Path) -> LoadedPolicy:
    """Rebuild the actor of an rsl-rl checkpoint (model_<i>.pt / latest.pt) inside a run folder."""
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from tscli.policy.recipe import check_run_recipe
    from tscli.recipe.load import load_recipe
    from tscli.recipe.rsl_rl_config import OBS_GROUP, to_rsl_rl_config

    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds on a corrupt file
        raise _unreadable(path, f"cannot be read as a checkpoint, truncated or corrupt? ({type(exc).__name__}: "
                                f"{_first_sentence(exc)})") from None
    if not isinstance(state, dict) or not isinstance(state.get("actor_state_dict"), dict):
        raise _unreadable(path, "neither a TorchScript policy nor an rsl-rl checkpoint (no actor_state_dict)")
    run_dir = run_folder_of(path)
    if run_dir is None:
        raise PolicyError(f"{path}: an rsl-rl checkpoint needs the {RECIPE_FILE} of its run folder (actor layout and "
                        f"env settings), looked in {path.parent} and {path.parent.parent}; fix: keep it in "
                        f"RUN/{CHECKPOINT_DIR}/ or pass RUN/export/policy.pt")
    check_run_recipe(run_dir / RECIPE_FILE)
    recipe = load_recipe(run_dir / RECIPE_FILE)
    actor_state = state["actor_state_dict"]
    obs_dim, act_dim = _dims_from_state(actor_state)
    cfg = dict(to_rsl_rl_config(recipe)["actor"])
    cfg.pop("class_name")
    obs = TensorDict({OBS_GROUP: torch.zeros(1, obs_dim)}, batch_size=[1])
    model = MLPModel(obs, {"actor": [OBS_GROUP]}, "actor", NUM_ACTIONS, **cfg)
    try:
        model.load_state_dict(actor_state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise PolicyError(f"{path}: actor weights do not fit the actor of {run_dir / RECIPE_FILE} "
                        f"(hidden dims {recipe.ppo.actor_hidden_dims}, {recipe.ppo.activation}): {first}") from None
    module = torch.jit.script(model.as_jit().to("cpu").eval())  # the same module export/policy.pt holds
    env_state = state.get("infos", {}).get("taskspace", {}).get("env", {})
    trained = env_state.get("total_steps")
    meta = _read_meta(run_dir)
    return LoadedPolicy(module=module, observation_dim=obs_dim, action_dim=act_dim, source=path,
                        kind="rsl-rl checkpoint", run_dir=run_dir, recipe_path=run_dir / RECIPE_FILE,
                        trained_steps=int(trained) if trained is not None else None,
                        robots_trained=tuple(meta.get("robots_trained", recipe.env.robots)),
                        observation_terms=tuple(meta.get("observation_terms", ())))


FOREIGN_SUFFIXES = {".onnx": "an ONNX export (for deployment; taskspace evaluates with torch)",
                    ".json": "a JSON file", ".toml": "a TOML file", ".jsonl": "a JSON-lines log"}
"""Files --checkpoint is sometimes given by mistake, and what they are."""


def load_checkpoint(path: Path) -> LoadedPolicy:
    """A TorchScript `.pt` or an rsl-rl checkpoint, told apart by the archive's contents."""
    path = Path(path)
    if path.is_dir():
        what = "a run folder" if (path / RECIPE_FILE).is_file() else "a folder"
        raise PolicyError(f"--checkpoint {path}: {path} is {what}, not a file; fix: pass --run {path}, "
                        f"or --checkpoint {path / POLICY_FILE}")
    if not path.is_file():
        raise PolicyError(f"{path}: no such checkpoint file; fix: pass {ACCEPTED}")
    kind = FOREIGN_SUFFIXES.get(path.suffix.lower())
    if kind is not None:
        raise _unreadable(path, f"this is {kind}")
    if is_torchscript(path):
        return load_torchscript(path)
    return load_rsl_rl_checkpoint(path)


def read_run_info(run_dir: Path) -> dict:
    """RUN/run.json as a dict; PolicyError naming the file if it is not a readable JSON object."""
    path = Path(run_dir) / RUN_FILE
    fix = "fix: restore it from a backup (taskspace train writes it when the run starts and ends)"
    info = read_json_object(path, fix, PolicyError)
    for key in ("versions", "machine"):
        if key in info and not isinstance(info[key], dict):
            raise PolicyError(f"{path}: {key} must be an object, got {info[key]!r}; {fix}")
    if "robots" in info and not (isinstance(info["robots"], list) and all(isinstance(r, str) for r in info["robots"])):
        raise PolicyError(f"{path}: robots must be a list of robot ids, got {info['robots']!r}; {fix}")
    return info


def load_run(run_dir: Path) -> LoadedPolicy:
    """The exported policy of a finished run folder (raises naming a missing or unreadable file)."""
    run_dir = Path(run_dir)
    check_run_folder(run_dir)
    info = read_run_info(run_dir)
    policy = load_torchscript(run_dir / POLICY_FILE, run_dir)
    if not policy.robots_trained:
        policy.robots_trained = tuple(info.get("robots", ()))
    return policy
