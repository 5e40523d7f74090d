"""The naive per-env PyBullet baseline runs on mixed robots and reports its stages."""

from __future__ import annotations

import pytest

from tscli.robots.registry import get_pack
from tscli.sim.errors import SimError
from tscli.sim.naive_baseline import naive_steps_per_s, run_naive_baseline


def test_naive_baseline_runs_on_mixed_robots():
    packs = [get_pack("lrmate200id4s"), get_pack("gofa5")]
    result = run_naive_baseline(packs, num_envs=3, steps=3, warmup=1)
    assert result.envs == 3 and result.steps == 3
    assert result.steps_per_s > 0
    assert set(result.stage_ms) == {"pose", "ik", "motors", "step", "contacts"}
    assert all(v >= 0 for v in result.stage_ms.values())
    assert naive_steps_per_s(packs[:1], 1, 2) > 0


def test_naive_baseline_rejects_empty_runs():
    with pytest.raises(SimError, match="num_envs"):
        run_naive_baseline([get_pack("gofa5")], num_envs=0, steps=3)
