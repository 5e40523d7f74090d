"""The naive per-env PyBullet baselines (minimal and matched work) run on mixed robots and report their stages."""

from __future__ import annotations

import pytest

from tscli.robots.registry import get_pack
from tscli.pybullet.errors import SimError
from tscli.bench.matched_baseline import STAGES, run_matched_baseline
from tscli.bench.naive_baseline import naive_steps_per_s, run_naive_baseline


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


def test_matched_baseline_runs_and_finds_a_folded_self_collision():
    # LR Mate 200iD/4S with J3 at its lower limit folds the forearm onto the shoulder (link_1 vs link_4/5)
    packs = [get_pack("lrmate200id4s"), get_pack("gofa5")]
    result = run_matched_baseline(packs, num_envs=3, steps=3, warmup=1, folded={0: [0.0, 0.0, -1.2, 0.0, 0.0, 0.0]})
    assert result.envs == 3 and result.steps == 3
    assert result.steps_per_s > 0
    assert set(result.stage_ms) == set(STAGES)
    assert all(v >= 0 for v in result.stage_ms.values())
    # the folded env collides at every step (its moves are rejected, so it stays folded); the others start at home
    assert result.self_collisions[0] == 4
    assert result.self_collisions[1:] == [0, 0]
