"""Rich tables of eval results (one per robot), shared by `taskspace eval` and `taskspace render`."""

from __future__ import annotations

from rich.markup import escape
from rich.table import Table


def _num(x, spec: str, unit: str = "") -> str:
    return "–" if x is None else f"{x:{spec}}{unit}"


def _pct(x) -> str:
    return "–" if x is None or x != x else f"{100 * x:.1f} %"


def robot_table(robot_id: str, r: dict) -> Table:
    """Table of one robot's eval entry (the JSON dict of `tscli.eval.results.robot_json`)."""
    trained = "trained on" if r.get("trained_on") else "not trained on"
    table = Table(title=escape(f"{robot_id}: {r['episodes']} episodes ({trained})"), title_justify="left")
    table.add_column("metric")
    table.add_column("value", justify="right")
    lo, hi = r["success_ci95"]
    table.add_row("success rate (95 % CI)", f"{_pct(r['success_rate'])}  [{_pct(lo)} – {_pct(hi)}]")
    for key, label, spec, unit in (("final_distance_m", "final distance", ".4f", " m"),
                                   ("final_angle_deg", "final angle", ".2f", "°")):
        s = r[key]
        table.add_row(f"{label} mean / median / p95",
                      f"{_num(s['mean'], spec)} / {_num(s['median'], spec)} / {_num(s['p95'], spec)}{unit}")
    table.add_row("episode length mean", f"{_num(r['episode_length_mean'], '.1f')} steps (limit {r['episode_length_limit']})")
    for key, label in (("collision_rate", "collision rate"), ("self_collision_rate", "self-collision rate"),
                       ("ik_failure_rate", "IK-failure rate"), ("workspace_violation_rate", "workspace-violation rate"),
                       ("time_out_rate", "time-out rate")):
        table.add_row(label, _pct(r[key]))
    if "safety_filter_rate" in r and r.get("safety_filter"):
        table.add_row("episodes the safety filter stepped in", _pct(r["safety_filter_rate"]))
    if "stall_handover_rate" in r and r.get("stall_handover"):
        table.add_row(f"episodes handed to the base step (stalled {r['stall_handover_steps']} steps)",
                      _pct(r["stall_handover_rate"]))
    scenes = r.get("scenes")
    if scenes:
        table.add_row("scenes with a blocked straight joint path", _pct(scenes["joint_path_blocked_rate"]))
        table.add_row("collision rate, free / blocked path",
                      f"{_pct(scenes['collision_rate_free_path'])} / {_pct(scenes['collision_rate_blocked_path'])}")
    table.add_row("tolerances", f"{r['pos_tolerance_m']:g} m, {r['angle_tolerance_deg']:g}°")
    table.add_row("tool path length mean", _num(r["path_length_mean_m"], ".3f", " m"))
    c = r["cycle_time_s"]
    table.add_row("est. cycle time (successful / all)", f"{_num(c['mean_success'], '.2f')} / {_num(c['mean_all'], '.2f')} s")
    table.caption = (f"phase {r['phase']} ({r['max_translation_m']:g} m, {r['max_rotation_deg']:g}° per step), "
                     f"{r['num_envs']} envs × {r['episodes_per_env']} episodes"
                     + (f" per chunk, {r['chunks']} chunks" if r.get("chunks", 1) > 1 else ""))
    return table
