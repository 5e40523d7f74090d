"""`taskspace simulate CELL.toml --place X0,X1,Y0,Y1 [--grid M]`: the reachability map of one robot."""

from __future__ import annotations

from rich.markup import escape
from rich.progress import Progress

from tscli.cli.fit_table import print_fit_table

PLACE_BEST = 3
"""Candidates the controllers run on."""


def place_command_part(console, process, chosen, packs, recipe, policy, controllers, place, grid, seed, out, force,
                       json_out, planner_cfg, gif=False, report=True, replay=None, timing="retimed",
                       programs=None) -> None:
    """The `--place` run; `replay`: the clearance (m) replay.html flags (None: no replay.html);
    `programs`: the robot programs' writer (`tscli.programs.write.program_writer`) or None."""
    from tscli.replay.simulation import replay_writer
    from tscli.simulate.outputs import write_json, write_outputs
    from tscli.simulate.place import heat_map, parse_region, reachability
    from tscli.simulate.runner import simulate
    from tscli.simulate.setup import SimulationError, build_setups

    if len(chosen) != 1:
        raise SimulationError(f"--place maps one robot, {len(chosen)} are selected "
                              f"({', '.join(p.id for p in chosen)}); fix: pass --robot ID")
    region = parse_region(place)
    placement, pack = chosen[0], packs[0]
    with Progress(console=console, transient=True) as progress:
        progress.add_task(f"reachability of {pack.id} on a {grid}×{grid} grid", total=None)
        pmap = reachability(process, pack, placement, recipe.env, region, grid, seed)
    best = pmap.best(PLACE_BEST)
    poses = [pmap.poses[j, i] for j, i in best]
    labels = [f"{pack.id}@{pmap.xs[i]:.3f},{pmap.ys[j]:.3f}" for j, i in best]
    setups = build_setups(process, [pack] * len(poses), [placement] * len(poses), recipe.env, base_poses=poses)
    with Progress(console=console, transient=True) as progress:
        task = progress.add_task("controllers on the best placements", total=len(setups) * len(controllers))
        result = simulate(process, setups, controllers, policy, recipe, planner_cfg, seed,
                          lambda rid, name: progress.update(task, advance=1), labels=labels, timing=timing)
    ranked = sorted(result.document()["robots"].items(),
                    key=lambda kv: (-max(c["targets_reached"] for c in kv[1]["controllers"].values()),
                                    min(c["cycle_time_s"] for c in kv[1]["controllers"].values())))
    best_label = ranked[0][0]
    extra = {"place": {"robot": pack.id, "region_m": list(region), "grid": grid, "xs_m": pmap.xs.tolist(),
                       "ys_m": pmap.ys.tolist(), "targets_with_free_ik": pmap.scores.tolist(),
                       "candidates": labels, "best": best_label,
                       "best_base_position_m": ranked[0][1]["base_pose"]["position_m"]}}

    def write(res, folder, doc):
        from tscli.simulate.report import FIGURES, write_report

        (folder / FIGURES).mkdir(exist_ok=True)
        heat_map(pmap, folder / FIGURES / "place.png", f"{pack.id}: targets with collision-free IK", best)
        if report:
            path = write_report(res, folder, doc, gif=gif)
            text = path.read_text()
            head = (f"## Placement of {pack.id}\n\nBase positions on a {grid}×{grid} grid over x ∈ [{region[0]}, "
                    f"{region[1]}], y ∈ [{region[2]}, {region[3]}] m, scored by the targets with a collision-free IK "
                    f"solution (−1: the start joints collide); the controllers ran on the {len(best)} best "
                    f"(+). Best: **{best_label}**.\n\n![placement]({FIGURES}/place.png)\n\n")
            path.write_text(text.replace("## Robot fit", head + "## Robot fit", 1))

    doc = write_outputs(result, out, force, write, extra, replay=replay_writer(replay, heat=pmap), programs=programs)
    print_fit_table(console, doc)
    console.print(f"best placement of {escape(pack.id)}: {escape(best_label)} (base x, y in m)", highlight=False)
    console.print(f"wrote {escape(str(out))}/", highlight=False)
    if json_out is not None:
        write_json(doc, json_out)
        console.print(f"wrote {escape(str(json_out))}", highlight=False)
