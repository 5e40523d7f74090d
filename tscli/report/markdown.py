"""Markdown pieces of the report (GitHub-flavoured: pipe tables, relative image links)."""

from __future__ import annotations

from typing import Iterable, Sequence

from tscli.recipe.schema import Recipe
from tscli.report.paper import PAPER_TABLE4


def table(header: Sequence[str], rows: Iterable[Sequence[object]], align: Sequence[str] | None = None) -> str:
    """A pipe table; align per column "l" or "r" (default: first left, others right)."""
    header = [str(h) for h in header]
    align = align or ["l"] + ["r"] * (len(header) - 1)
    sep = [":---" if a == "l" else "---:" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    for row in rows:
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join(lines)


def _cell(c: object) -> str:
    return "–" if c is None else str(c).replace("|", "\\|")


def num(x, spec: str) -> str:
    return "–" if x is None else f"{x:{spec}}"


def pct(x) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def provenance_section(info: dict) -> str:
    """run.json as a table: status, timing, seed, commit, versions, machine."""
    v = info.get("versions", {})
    m = info.get("machine", {})
    wall = info.get("wall_time_s")
    rows = [
        ("status", info.get("status")),
        ("started", info.get("started")),
        ("wall time", f"{wall / 60:.1f} min" if isinstance(wall, (int, float)) else None),
        ("iterations / env steps", f"{info.get('iterations', '–')} / {info.get('steps', '–'):,}"
         if isinstance(info.get("steps"), int) else info.get("iterations")),
        ("seed", info.get("seed")),
        ("recipe file", f"`{info['recipe']}`" if info.get("recipe") else None),
        ("git commit", f"`{info['git_commit']}`" if info.get("git_commit") else None),
        ("versions", ", ".join(f"{k} {val}" for k, val in v.items() if val)),
        ("machine", f"{m.get('platform', '')}, {m.get('cpu_count', '?')} CPUs, torch threads {m.get('torch_threads', '?')}"),
    ]
    return table(("field", "value"), rows, ("l", "l"))


def recipe_section(recipe: Recipe) -> str:
    """Env, phases and PPO settings of the run's recipe."""
    e, ppo = recipe.env, recipe.ppo
    env_rows = [
        ("robots", ", ".join(e.robots)), ("parallel envs", e.num_envs),
        ("episode length", f"{e.episode_length} steps"),
        ("success tolerance", f"{e.pos_tolerance_m:g} m and {e.angle_tolerance_deg:g}°"),
        ("obstacles per scene", f"{e.obstacles.min_count}–{e.obstacles.max_count} ({', '.join(e.obstacles.kinds)})"),
        ("episode ends on", ", ".join(e.terminations) or "success / time-out only"),
        ("IK", f"{e.ik_iterations} damped-least-squares iterations per step"),
        ("infeasible moves", "rejected (robot stays)" if e.reject_infeasible else "executed"),
    ]
    phase_rows, start = [], 0
    for ph in e.phases:
        phase_rows.append((ph.name, f"{ph.max_translation_m:g} m", f"{ph.max_rotation_deg:g}°",
                           f"{start:,} → {ph.until_step:,}"))
        start = ph.until_step
    ppo_rows = [
        ("samples per iteration", f"{recipe.steps_per_iteration:,} ({e.num_envs} envs × {ppo.num_steps_per_env})"),
        ("epochs × mini-batches", f"{ppo.num_learning_epochs} × {ppo.num_mini_batches}"),
        ("learning rate", f"{ppo.learning_rate:g} ({ppo.schedule})"),
        ("γ, λ, clip", f"{ppo.gamma:g}, {ppo.lam:g}, {ppo.clip_param:g}"),
        ("entropy coefficient", f"{ppo.entropy_coef:g}"),
        ("actor / critic", f"{ppo.actor_hidden_dims} / {ppo.critic_hidden_dims}, {ppo.activation}"),
    ]
    return "\n\n".join([table(("env", "value"), env_rows, ("l", "l")),
                        table(("phase", "max translation / step", "max rotation / step", "env steps"), phase_rows),
                        table(("PPO", "value"), ppo_rows, ("l", "l"))])


def table4_section(robot_id: str, r: dict) -> str:
    """Table 4 of the paper with our row for one robot beneath its two models."""
    rows = [(p.model, p.success_rate, f"{p.final_distance_m:.4f}", f"{p.final_angle_deg:.4f}",
             f"{p.episode_length:.4f}") for p in PAPER_TABLE4]
    lo, hi = r["success_ci95"]
    trained = "trained on" if r.get("trained_on") else "not trained on"
    rows.append((f"**ours: {robot_id}** ({trained}, n = {r['episodes']})",
                 f"**{num(r['success_rate'], '.4f')}** [{num(lo, '.3f')}, {num(hi, '.3f')}]",
                 f"**{num(r['final_distance_m']['mean'], '.4f')}**", f"**{num(r['final_angle_deg']['mean'], '.4f')}**",
                 f"**{num(r['episode_length_mean'], '.4f')}**"))
    return table(("Model", "Success rate", "Mean end distance (m)", "Mean end angle (deg)", "Mean episode length"), rows)


def accuracy_section(robots: dict) -> str:
    """Median and p95 of the final errors, tolerances and episode-length limit per robot."""
    rows = []
    for rid, r in robots.items():
        d, a = r["final_distance_m"], r["final_angle_deg"]
        rows.append((rid, f"{num(d['mean'], '.4f')} / {num(d['median'], '.4f')} / {num(d['p95'], '.4f')}",
                     f"{num(a['mean'], '.2f')} / {num(a['median'], '.2f')} / {num(a['p95'], '.2f')}",
                     f"{r['pos_tolerance_m']:g} m, {r['angle_tolerance_deg']:g}°",
                     f"{r['phase']} ({r['max_translation_m']:g} m, {r['max_rotation_deg']:g}°)",
                     r["episode_length_limit"]))
    return table(("robot", "final distance mean / median / p95 (m)", "final angle mean / median / p95 (deg)",
                  "tolerances", "action phase", "episode limit"), rows)


def feasibility_section(robots: dict) -> str:
    """Per-episode event rates per robot (the paper's missing feasibility table)."""
    rows = [(rid, r["episodes"], pct(r["success_rate"]), pct(r["collision_rate"]), pct(r["self_collision_rate"]),
             pct(r["obstacle_collision_rate"]), pct(r["tool_collision_rate"]), pct(r["ik_failure_rate"]),
             pct(r["workspace_violation_rate"]), pct(r["joint_limit_rate"]), pct(r["time_out_rate"]),
             pct(r["safety_filter_rate"]) if r.get("safety_filter") else "off",
             pct(r["stall_handover_rate"]) if r.get("stall_handover") else "off")
            for rid, r in robots.items()]
    return table(("robot", "episodes", "success", "any collision", "self collision", "obstacle collision",
                  "tool collision", "IK failure", "workspace violation", "joint limit", "time-out",
                  "safety filter stepped in", "handed to the base step"), rows)


def production_section(robots: dict) -> str:
    """Tool path length and estimated cycle time per robot."""
    rows = []
    for rid, r in robots.items():
        c, pl = r["cycle_time_s"], r["path_length_m"]
        rows.append((rid, f"{num(pl['mean'], '.3f')} / {num(pl['median'], '.3f')}", num(c["mean_success"], ".2f"),
                     num(c["median_success"], ".2f"), num(c["mean_all"], ".2f"),
                     f"{num(r['episode_length_mean'] * r['control_period_s'], '.1f')}"
                     if r.get("episode_length_mean") is not None else None))
    return table(("robot", "tool path mean / median (m)", "cycle time, successful: mean (s)", "median (s)",
                  "all episodes: mean (s)", "episode length × control period (s)"), rows)
