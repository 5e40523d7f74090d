"""How much does a policy add to its joint-path base where the joint line is clear? Runs the
policy controller of `taskspace simulate` on one cell and robot and reads, on every step, the
`base_path_clear` observation (8 samples) and the policy's action, then prints per segment the
steps, how many had a clear line, and the mean of the action's largest component on clear and on
blocked steps (a zero action follows the line; the residual gain is 2, so 0.5 is a full step).

    .venv/bin/python benchmarks/clear_line_actions.py cells/machine_tending.toml lrmate200id4s [--run RUN]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cell")
    parser.add_argument("robot")
    parser.add_argument("--run", help="run folder of the policy (default: the shipped one)")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from typer.testing import CliRunner

    import tscli.simulate.cell_env as cell_env
    from tscli.cli.app import app
    from tscli.env.observations import BasePathClearTerm, LineSamples
    from tscli.runtime.runtime import PolicyRuntime

    last: list[tuple[bool, float]] = []
    segments: dict[str, list[tuple[bool, float]]] = {}
    step, after_step = PolicyRuntime.step, cell_env._Lane.after_step

    def logged_step(self, action):
        clear = BasePathClearTerm(self.env, LineSamples(samples=8))(self.env)[0, 0]
        last[:] = [(bool(clear > 0), float(action[0].abs().max()))]
        return step(self, action)

    def logged_after_step(self, q, own, runs, reached):
        segments.setdefault(self.setup.targets[self.index].name, []).append(last[0])
        return after_step(self, q, own, runs, reached)

    PolicyRuntime.step = logged_step
    cell_env._Lane.after_step = logged_after_step
    with tempfile.TemporaryDirectory() as out:
        command = ["simulate", args.cell, "--robot", args.robot, "--controller", "policy", "-o", out, "--force",
                   "--no-report"] + (["--run", args.run] if args.run else [])
        result = CliRunner().invoke(app, command)
        if result.exit_code != 0:
            sys.exit(result.output.strip().splitlines()[-1])
    print(f"{'segment':20} {'steps':>5} {'clear':>5} {'|a| clear':>9} {'|a| blocked':>11}")
    for name, seg in segments.items():
        on = [a for c, a in seg if c]
        off = [a for c, a in seg if not c]
        mean = lambda xs: f"{sum(xs) / len(xs):.2f}" if xs else "–"  # noqa: E731
        print(f"{name:20} {len(seg):5} {len(on):5} {mean(on):>9} {mean(off):>11}")


if __name__ == "__main__":
    main()
