"""Write docs/results/README.md: one table, every number read from the committed eval JSON files.

    .venv/bin/python docs/results/build_table.py

First a side-by-side table (the paper's model A, our paper recipe as written, the paper-faithful
recipe, our best recipe alone and with its runtime layers; `SIDE_BY_SIDE`), then one row per
robot for the paper's best models A and B (Table 4, as published) and every eval file under
docs/results/<folder>/eval/*.json (paper recipe, paper-faithful, best, zero-shot transfer).
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
FOLDERS = {"paper": "our paper recipe (Table 2 as written)",
           "paper-faithful": "paper-faithful recipe (the paper's formulation)", "best": "our best recipe",
           "transfer": "transfer recipe (trained on LR Mate + CRX only)",
           "cells": "cells recipe (best + cell scenes)",
           "process": "process recipe (cells + process moves)",
           "process-finetune": "process-finetune recipe (the shipped policy: process, fine-tuned to follow a clear "
                               "joint line, with a damped step IK)"}
MIXED_SCENES = ("cells", "process", "process-finetune")
"""Folders whose recipes train on a scene mix of their own: their evals are labelled by scenes."""
ROBOTS = ("lrmate200id4s", "crx10ia", "gofa5")
SIDE_BY_SIDE = [
    # (column head, folder, eval file suffix after <robot>-seed1000-n2000)
    ("our paper recipe, Table 2 as written", "paper", ""),
    ("paper-faithful, policy alone", "paper-faithful", ""),
    ("best, policy alone", "best", "-filteroff-handoveroff-tol10mm5deg"),
    ("best, policy alone", "best", "-filteroff-handoveroff"),
    ("best + safety filter + stall handover", "best", "-tol10mm5deg"),
]
"""Columns of the side-by-side table after the paper's model A: committed eval files, one per robot."""
PAPER_A = {"success": "~1", "distance": "0.0082", "angle": "5.5473", "length": "74.9877", "collision": "not logged"}
PAPER_ROWS = [
    ("paper: best model A", "shared policy, 3 robots", "~1", "0.0082", "5.5473", "74.9877", "not logged"),
    ("paper: best model B", "shared policy, 3 robots", "0.9995", "0.0285", "12.8671", "148.6766", "not logged"),
]
NOTES = """
## Notes (measured on the 2-core machine; commands in the session notes of the issues)

- **Paper recipe as written** (Table 2: 25 envs, 0.3 m / 80° then 0.6 m / 20° per step, 2 M steps,
  std-1 exploration) learns almost nothing here: ~1 % success at 3 cm / 15°, most episodes end in a
  collision and every episode has commanded steps the IK cannot reach. The paper leaves out the
  tolerances, reward weights, episode length and obstacle placement that its numbers depend on.
  (This policy was trained before the scene fix below; its eval files are re-measured on the
  fixed scenes.)
- **What made learning work** (ablations, 2 000 eval episodes per robot unless noted): initial
  action std 0.5 instead of 1.0 with a strong fine-shaping term and a 0.03 m / 6° fine phase
  (training success at 200 k steps 0.03 → 0.84); a fixed learning rate 5e-4 instead of rsl-rl's
  adaptive schedule (which sat at its 1e-5 floor; same success in half the steps; now decayed
  linearly to 5e-5, since the fixed rate degraded the policy after ~1.5 M steps); collision
  penalties × 5 plus a proximity penalty within 5 cm of obstacles (collisions 6.3 % → 5.2 %).
- **Hovering fixed** (2026-12-14): the per-step `fine_shaping` reward paid the policy for parking
  5–9 mm from the target until the time-out (its actions there were ~0.01 of full scale). The
  potential-based `fine_progress` term (change of the same exponential per step) removed that
  optimum: time-outs 10–11 % → 3–4 %, success at 5 mm / 2° 0.84 → 0.90 (with a linear learning-rate
  decay 5e-4 → 5e-5, 512 envs and 3 M steps; another seed within 1 point).
- **Direction probes** (`env.observe_probes`): the policy sees no joint angles, and most of its
  collisions were links far from the tool (median 0.7 m from it on the CRX) early in the episode
  (median step 5). Telling it, in task space, whether a step along ±x, ±y, ±z would collide
  (IK + feasibility of six probe poses per env and step) halved the collisions at 5 mm / 2°:
  CRX 6.85 → 2.80 %, GoFa 7.95 → 4.55 %, LR Mate 4.55 → 1.85 %, unseen UR5e 10.55 → 6.85 %,
  UR10e 11.05 → 8.80 %; success 0.907 → 0.912 (trained robots), 0.85 → 0.90 (URs); time-outs rose
  to 4–7 % (the policy stops more often). An observation of where on the arm each obstacle is
  nearest (`env.observe_body_points`) did not help within the same budget.
- **Action probes and a precise last phase** (2026-12-15): traces of the probe policy's eval
  (500 episodes per robot) sorted its failures into time-outs parked 5–7 mm from the target with
  zero action (0.6–2.8 % of episodes: the noisy training policy still drifted in, training success
  0.954 against 0.91 in eval), time-outs against a joint limit (base or wrist roll on CRX / GoFa,
  wrist bend on the LR Mate; 2–3 %) and collisions, mostly on full diagonal steps with a rotation
  that no axis probe tries (2–4 %). Action probes (`env.observe_action_probes`: would repeating
  the last action, or the step straight at the target, collide?) raised success at 5 mm / 2° from
  0.9145 / 0.908 / 0.914 to 0.9415 / 0.9345 / 0.910 (LR Mate / CRX / GoFa); a last phase whose
  success needs 0.7 × the tolerances (`phases[].success_margin = 0.3` from 1.5 M steps) took it
  to 0.9515 / 0.935 / 0.9175 and removed the parking (1–3 of 500 episodes). A margin from the
  start of training stalls learning (0.07–0.11 success at 1.6 M steps). Joint-limit margins in the
  observation (`env.observe_limit_margins`) did not help (LR Mate time-outs 6.7 → 20.9 %, twice).
- **Joint velocity limits** (`env.sim2real.limit_joint_velocity`, 2026-12-15): the joint-limit
  stalls began where the tool passed near the base axis (shoulder singularity) and the IK spun
  the base or wrist roll by up to 1.5 rad in three steps into its limit, faster than the arm can
  move. Boxing each IK step to velocity limit × 0.1 s: 0.9515 / 0.935 / 0.9175 → 0.950 / 0.9445 /
  0.947 at 5 mm / 2° (GoFa time-outs 4.2 → 1.8 %). A second seed of the recipe without it read
  0.932 / 0.9215 / 0.9225: differences under ~1 point are seed noise.
- **Residual actions and a safety filter** (2026-12-15, session 4). The best policy's training
  success had sat at ~0.95 from 1 M steps on, whatever was changed: 256-unit layers (0.950 / 0.952 /
  0.932, 13.5 min), no termination on collision attempts (0.856 / 0.915), a cylinder-coordinate base
  path (worse than the straight one for a zero-action controller, not trained). Two changes moved it:
  *residual actions* (`env.action_base = "straight"`: the executed step is the straight-line step at
  the target plus 2 × the action; action std 0.25) — time-outs 3.8 / 3.1 / 1.8 % → 2.4 / 2.1 / 2.1 %,
  median final distance 3.0 → 2.0 mm, collisions up; and a *safety filter* in the eval
  (`env.safety_filter = "eval"`: a step whose body would collide is replaced by the feasible probe
  step closest to it in direction, instead of ending the episode). Both together, 5 mm / 2°:
  0.9715 / 0.973 / 0.967 (URs 0.9725 / 0.963), collisions 0.05 / 0.15 / 0.45 %, the filter stepping
  in in 1.5–4.8 % of episodes. The same policy without the filter (`-filteroff` files): 0.9585 /
  0.952 / 0.934; the previous best policy with the filter: 0.966 / 0.964 / 0.955. Trained with the
  filter on, a policy leaned on it (filter in 7–10 % of episodes, 0.9555 / 0.9565 / 0.9485), so the
  recipe trains without it. Probing the straight-line step instead of the per-axis clipped one
  (`env.action_probe_toward = "straight"`): 0.9745 / 0.9665 / 0.9585, not adopted.
- **Straight-line baseline** (measured with the straight-line controller, since removed; same scenes and metrics, no
  learning): 0.9505 / 0.9325 / 0.9085 (URs 0.9305 / 0.9265) alone, 0.9755 / 0.968 / 0.955 (URs
  0.9645 / 0.9575) with the safety filter, collisions 0.65–2.05 %. The best policy adds 0.8–2.6
  points alone and −0.4 to +1.2 with the filter, and 3–13× fewer collisions; the session-3 best
  policy was no better than the straight line on the LR Mate. Gain 1 or 1.5 instead of 2
  (`env.residual_gain`): 0.970 / 0.973 / 0.968 and 0.972 / 0.963 / 0.959, within noise. A penalty
  near the base axis (`reward.axis_proximity = 1`): 0.964 / 0.980 / 0.9575, not adopted; at 2
  within 0.2 m the training collapsed (ending the episode early beat the per-step penalty).
  The joint-path controller (a zero action under `env.action_base = "joint_path"`,
  `python benchmarks/joint_path_baseline.py`): 0.993 / 0.981 / 0.9795 (URs
  0.986 / 0.9775) with the filter, collisions 0.45–1.95 %, time-outs 0.15–0.4 %; 0.9625 / 0.9415 /
  0.9475 alone (collisions 3.75–5.75 %). The best joint-path policy adds 0.3–1.7 points with the
  filter (collisions to 0–0.05 %) and 3.0–3.8 points alone.
- **Joint-path residual actions** (2026-12-15, session 5). What limited the straight-base recipe:
  time-outs (2.5–3 %), 7 of 12 traced CRX ones against the wrist-roll or base limit after the base
  had turned far the wrong way (the straight tool path passing near the base axis, the shoulder
  singularity); with 300 instead of 100 steps they stayed (stalls, not slow approaches). The
  targets are the tool poses of joints within ±45° of the start, so the straight *joint-space*
  line to them stays inside the limits. `env.action_base = "joint_path"`: each reset solves the
  target pose for the joints nearest the start (LM from the start, global IK where that fails;
  the sampled target joints are never used), and each base step commands the tool pose 1/k of the
  way along the joint line (k the whole steps left), the IK warm-started on that line. As a
  zero-action controller, obstacle-free: 1.000 / 0.999 / 1.000 against the straight line's 0.977 /
  0.988 / 0.959 (1 000 episodes). Trained (3 M steps, one training each, 5 mm / 2°): joint path
  alone 0.9855 / 0.9825 / 0.985; its deterministic policy parked 9–12 mm short, cancelling the base
  step, so *the base step alone makes the last step* (`env.residual_fade_steps = 1`); near a wrist
  singularity the IK from the current joints did not follow the line (it takes the smallest joint
  motion for the tiny tool motion), hence the warm start — together 0.995 / 0.9925 / 0.994,
  collisions 0 %, mean distance 0.7 / 1.5 / 1.6 mm, mean angle 0.08–0.11°. 2.4 M steps read the
  same (0.996 / 0.9915 / 0.9935; seed 1 0.9985 / 0.9875 / 0.994) in 8:21 instead of 11:19, and the
  stall counter in the observation (`env.observe_stall`) 0.996 / 0.9935 / 0.9965 (within noise) —
  today's recipes/best.toml (seed 1: 0.994 / 0.989 / 0.995). The CRX-10iA is the last robot short
  of 0.995: its remaining time-outs (0.65 %) are the deterministic policy overriding the base step
  for the whole episode (drifting away or cycling). Twice the CRX envs (`env.robot_weights =
  [1, 2, 1]`) read 0.9945 / 0.9835 / 0.996, not adopted.
- **Stall handover** (2026-12-15, session 6; `env.stall_handover = "eval"`,
  docs/environment.md). The last time-outs were the deterministic policy overriding, for the whole
  episode, a base step that would have reached the target. After 20 steps without progress the
  base step now takes over — along a joint line to the goal joints checked clear of obstacles,
  self-collision, floor and workspace (24 samples), or, where that line is blocked, to the
  quickest other IK branch of the target with a clear line that fits in the episode (8 global-IK
  tries). Same weights (it is off in training; the retrained run's weights are bit-identical to
  the session-5 run's), 2 000 episodes at 5 mm / 2°, eval seeds 1000 / 2000 / 3000, without →
  with: LR Mate 0.996 / 0.9965 / 0.996 → 0.9975 / 0.9985 / 0.999, CRX 0.9935 / 0.994 / 0.992 →
  0.997 / 0.9975 / 0.995, GoFa 0.9965 / 0.995 / 0.995 → 0.998 / 0.997 / 0.9965; UR5e 0.9855 →
  0.995, UR10e 0.9815 → 0.9915 (seed 1000). Handed over: 0.25–0.4 % of the trained robots'
  episodes, 1.2 % of the URs'. A first version without the line check handed over into obstacles:
  6 of 15 handed-over CRX episodes collided (collisions 0 → 0.3 %); without the other branches,
  CRX read 0.9955. Trained with the handover on (`"always"`, two training seeds × three eval
  seeds) it read the same within noise (CRX 0.9959 against 0.9951, GoFa 0.9968 against 0.9969),
  so it stays out of training. Other training seeds of the recipe, with the handover, eval seeds
  1000 / 2000 / 3000: seed 1 LR Mate 0.9975 / 0.9985 / 0.9985, CRX 0.994 / 0.995 / 0.992, GoFa
  0.997 / 0.995 / 0.998; seed 2 0.999 / 0.999 / 0.999, 0.9955 / 0.9955 / 0.997, 0.9975 / 0.997 /
  0.998 (the CRX over 9 evals of 3 training seeds: 0.9954). Rows "+ safety filter" alone are the
  `-handoveroff` files; "policy alone" rows have neither.
- **UR collision model fixed (2026-12-15)**: the plugin's capsules followed the DH line; its
  diagonal forearm capsule overlapped the wrist housings (self collision in 44 % of random UR5e
  configurations). The tubes now sit beside the DH line by ur_description's shoulder / elbow
  offsets (kinematics unchanged): 22 %, and UR self-collision episodes of the old best policy
  3.9 → 1.7 % (UR5e), 4.8 → 1.8 % (UR10e). Every UR eval file here was re-measured on the new packs.
- **Scene bug fixed (2026-12-14)**: obstacle candidates were rejected when the tool was within
  3 cm of *its own arm*, not only of the obstacle: every UR5e scene was empty and GoFa scenes held
  fewer obstacles (1.0 instead of 1.4 per scene). Every eval file in this table was re-measured on
  the fixed scenes; the best and transfer policies were retrained on them (the paper recipe's
  35-minute run was not).
- **Quickstart**: with 0–3 obstacles it reached 0.87–0.92 success at 1 cm / 5° on 2 000 episodes
  per robot (one policy read 0.912 on GoFa with 500 episodes and 0.888 with 2 000, same seed);
  it now uses at most one obstacle per scene.
- **Transfer**: the policy trained on the two FANUC arms (joint-path residual actions, safety filter
  and the stall handover in the eval, `recipes/transfer.toml`) reaches, at 1 cm / 5°, 0.9965 on the
  unseen GoFa, 0.9935 on the UR5e and 0.991 on the UR10e (0.9985 / 0.9965 on the trained LR Mate /
  CRX); at 5 mm / 2° 0.9965 / 0.993 / 0.991; without the handover (`-handoveroff` files, 5 mm / 2°)
  0.994 / 0.9875 / 0.9835 (at 1 cm / 5°, session 5: 0.994 / 0.986 / 0.986); the policy alone
  (`-filteroff-handoveroff`) 0.9695 / 0.9795 / 0.9755. The best policy, trained on GoFa too, reads
  0.990 / 0.993 on the URs at 1 cm / 5°. The session-4 straight-base transfer policy read 0.9705 /
  0.980 / 0.971 at 1 cm / 5°. (Figures of the committed files, per-episode scenes; the
  stream-seeded files read 0.996 / 0.9935 / 0.9945 at 1 cm / 5°, 0.9985 / 0.992 / 0.993 at 5 mm / 2°.)
- **Per-episode scene seeds (2026-12-16)**: eval now draws episode i's scene (start, target,
  obstacles) from (seed, robot, i) alone (`env.episode_seeds`) and runs each robot's episodes in
  chunks of 500 (125 envs × 4), so that `eval --workers` gives the same file as one process and
  two policies meet the same scenes. Every eval file of `paper/`, `best/` and `transfer/` was
  re-measured that way (same seed 1000, 2 000 episodes, same overrides): success within noise of
  the stream-seeded files (45 files, |new − old| / standard error 0.63 on average, at most 2.1; the
  mean success 0.8831 both). Best + safety filter + stall handover at 5 mm / 2°: LR Mate / CRX /
  GoFa 0.9975 / 0.9970 / 0.9980 → 0.9980 / 0.9975 / 0.9975, UR5e / UR10e 0.9950 / 0.9915 →
  0.9900 / 0.9930; the policy alone 0.9925 / 0.9795 / 0.9780 → 0.9905 / 0.9835 / 0.9770. Figures
  in the other notes were measured on the stream-seeded scenes.
"""

BEST_HISTORY = """
## How recipes/best.toml was built

Each change against `recipes/quickstart.toml`, in the order it was made, with what it measured
(success at 5 mm / 2° for LR Mate / CRX / GoFa unless said otherwise; the recipe keys named here
that no longer exist were removed from the code after these measurements: `env.action_base =
"straight"`, `env.observe_limit_margins`, and, measured in the session notes, the quadratic action
curve, probe lookaheads and "toward" variants, obstacle body points and the base-axis penalty):

  - tolerances 5 mm / 2° (the issue's targets), fine-shaping length scales to match;
  - fixed learning rate 5e-4: the adaptive schedule sat at its 1e-5 floor for most of the
    quickstart run (KL above 2 × desired_kl after almost every update);
  - collision penalties ×5 on top of terminating the episode;
  - a proximity penalty within 5 cm of an obstacle (collision rate 6.3 % → 5.2 % averaged over
    the three robots, success 0.834 → 0.841, 2 000 episodes each);
  - fine_progress (potential-based) instead of fine_shaping (paid every step): the old policy
    parked 5–9 mm from the target until the time-out, collecting fine_shaping; success
    0.841 → 0.878 and time-outs 10–11 % → 4–8 % (1 000 episodes per robot, 1.5 M steps);
  - a linear learning-rate decay 5e-4 → 5e-5 over 2 M steps (fixed 5e-4 degraded after
    ~1.5 M steps): success 0.878 → 0.899, time-outs 3–4 % (another seed: within 1 point);
  - 512 envs and 3 M steps: success 0.903 → 0.909 (2 000 episodes per robot; about the seed
    spread, but not worse on any robot), still under 10 minutes;
  - direction probes in the observation (would a step along ±x, ±y, ±z collide?): collisions
    6.85 / 7.95 / 4.55 % → 2.80 / 4.55 / 1.85 % (CRX / GoFa / LR Mate), success 0.907 → 0.912
    at 5 mm / 2°, unseen UR5e 0.853 → 0.898 and UR10e 0.851 → 0.893 (2 000 episodes each);
  - action probes (would repeating the last action, or the step straight at the target, collide?):
    most remaining collisions came from full diagonal steps with a rotation that no axis probe
    tries; success at 5 mm / 2° 0.9145 / 0.908 / 0.914 → 0.9415 / 0.9345 / 0.910 (LR Mate / CRX /
    GoFa, 2 000 episodes each), time-outs 6.7 / 6.4 / 4.0 % → 4.2 / 4.3 / 4.4 %;
  - a last "precise" phase whose success needs 0.7 × the tolerances (3.5 mm / 1.4°) from 1.5 M
    steps on: the deterministic policy had parked 5–7 mm from the target with zero action, where
    the noisy training policy still drifted in (training success 0.954 against 0.91 in eval);
    with action probes: 0.9415 / 0.9345 / 0.910 → 0.9515 / 0.935 / 0.9175. A margin of 0.2 from
    2.2 M steps gave 0.945 / 0.925 / 0.924; a margin from the start of training stalled learning
    (success 0.07–0.11 at 1.6 M steps). Joint-limit margins in the observation
    (`env.observe_limit_margins`) were tried on the probe recipe and dropped: LR Mate time-outs
    6.7 → 20.9 %;
  - joint velocity limits in the IK (each step moves a joint at most velocity limit × 0.1 s,
    as a real controller would): passing near the base axis (the shoulder singularity) had spun
    the base to its limit in a few steps, leaving the arm stuck; success 0.9515 / 0.935 / 0.9175
    → 0.950 / 0.9445 / 0.947, GoFa time-outs 4.2 → 1.8 % (a second seed of the recipe without
    them read 0.932 / 0.9215 / 0.9225: the spread is about 1 point);
  - residual actions (`env.action_base = "straight"`, action std 0.25 so that the step's noise
    stays 0.5 with the gain of 2): a zero action goes straight at the target and the policy
    learns the detours; 0.950 / 0.9445 / 0.947 → 0.9585 / 0.952 / 0.934, time-outs 3.8 / 3.1 /
    1.8 % → 2.4 / 2.1 / 2.1 %, collisions up (1.2 / 2.4 / 3.45 % → 1.75 / 2.75 / 4.55 %);
  - a safety filter in the eval (`env.safety_filter = "eval"`): a step whose body would collide
    is replaced by the closest feasible probe step instead of ending the episode. With it the
    residual policy reads 0.9715 / 0.973 / 0.967 with collisions 0.05 / 0.15 / 0.45 % (the
    previous best policy: 0.966 / 0.964 / 0.955). Trained with the filter on, the policy leaned
    on it (0.9555 / 0.9565 / 0.9485), so it is off in training. For scale: the straight-line
    controller with the same filter reads 0.9755 / 0.968 / 0.955 (the straight-line controller, since removed);
  - joint-path residual actions (`env.action_base = "joint_path"`, `env.residual_fade_steps = 1`):
    the base step follows the joint-space line to the target's IK solution nearest the start
    (the IK warm-started on that line), and the base step alone makes the last step onto the
    target. The straight tool path had spun the base or a wrist joint to its limit near
    singularities (most of the 2.5–3 % time-outs). 3 M steps: 0.9715 / 0.973 / 0.967 →
    0.995 / 0.9925 / 0.994, collisions 0.05 / 0.15 / 0.45 % → 0 / 0 / 0 %, mean distance
    4.0 / 6.1 / 7.5 → 0.7 / 1.5 / 1.6 mm. Without the fade the deterministic policy parked
    9–12 mm short, cancelling the base step (0.9755 / 0.9825 / 0.986); a fade over 2 steps read
    0.9935 / 0.988 / 0.9955. For scale: the joint-path controller alone (zero action) with the
    filter reads 0.993 / 0.981 / 0.9795, its failures mostly collisions (0.45 / 1.65 / 1.9 %);
  - 2.4 M steps (fine until 1.2 M, precise until 2.4 M) instead of 3 M: 0.996 / 0.9915 / 0.9935
    (seed 1: 0.9985 / 0.9875 / 0.994), 8:21 wall with another training on the other core
    (3 M steps: 11:19);
  - the steps since the last progress in the observation (`env.observe_stall`): the last
    time-outs were a deterministic policy cycling or drifting with the same observation;
    0.996 / 0.9915 / 0.9935 → 0.996 / 0.9935 / 0.9965, time-outs 0.4 / 0.9 / 0.6 % → 0.4 / 0.7 /
    0.4 % (one training each; within the ±0.3-point binomial noise at 2 000 episodes);
  - a stall handover in the eval (`env.stall_handover = "eval"`): after 20 steps without
    progress the joint-path base step takes over, along a joint line to the goal (or to another
    IK branch of the target) that is checked clear first. Same weights (training is unchanged),
    2 000 episodes at 5 mm / 2° for each of the eval seeds 1000 / 2000 / 3000, without → with:
    LR Mate 0.996 / 0.9965 / 0.996 → 0.9975 / 0.9985 / 0.999, CRX 0.9935 / 0.994 / 0.992 →
    0.997 / 0.9975 / 0.995, GoFa 0.9965 / 0.995 / 0.995 → 0.998 / 0.997 / 0.9965, collisions
    0–0.1 % both ways. Handing over without the line check turned stalls into collisions
    (6 of 15 CRX handovers); training with the handover on ("always", two seeds) read the same
    within noise, so the recipe trains without it.
"""

PROCESS_HISTORY = """
## How recipes/process.toml and recipes/process-finetune.toml were built (the shipped policy)

The bar (issue 17): on every example cell and robot where the planner completes the process, the
policy controller completes it too, collision-free, within 1.25× the planner's cycle time, with a
policy share ≥ 0.8, and the shipped policy keeps ≥ 0.995 on the standard reach eval. (The counts
below used the velocity-only cycle time; with the retimed timing of issue 31 the shipped policy
met the bar on 11 / 19, and 13 / 19 once the policy's and the planner's free segments were
retimed through their 1 mm waypoints instead of a spline through every row (policy retimed /
velocity-only 1.97–3.32× → 1.92–3.21×, mean 2.45 → 2.38; planner mean 2.03 → 1.96 in one paired
run; against the planner results committed before, with the policy alone through its waypoints:
14 / 19): docs/process-simulation.md, "The example cells".) Counted with
`.venv/bin/python benchmarks/process_bar.py --run RUN` (the 19 cell × robot processes the planner
completes); standard reach eval: `taskspace eval --run RUN --robot all --episodes 2000 --set
'scenes={}' --set env.obstacles.max_count=3 --set env.targets.wide_fraction=0` (seed 1000, 5 mm /
2°, safety filter + stall handover), LR Mate / CRX / GoFa / UR5e / UR10e.

  - `docs/results/best` (the shipped policy before): 8 / 19 meet the bar.
  - `docs/results/cells` (`recipes/cells.toml`): 10 / 19; standard reach 0.9985 / 0.9950 / 0.9960 /
    0.9935 / 0.9935 (an earlier note called it a regression: that eval ran on its own scene mix).
  - Why the rest miss: the process moves are larger than anything in training. The joint-path
    controller's moves on the four cells reach 100–280° on their largest joint (reach targets are
    drawn within ±45° per joint of the start), and many start from a pose half a turn away about
    the tool axis, where the pose error's rotation vector flips: the policy turned the wrist the
    other way and the stall handover had to bring it back (seam on CRX: 300° of J6). And where
    the policy leaves the joint line, its joints stop moving in step, which the cycle time (sum of
    each step's slowest joint) punishes even when the tool path is no longer.
  - Fine-tuning the cells policy (`run.init_checkpoint`, 1.5 M steps at the precise phase, lr
    2e-4, motion_time 0.3, residual_magnitude 0.1) on targets within ±120° (±90°) of starts within
    ±120° (±90°) of home: 7 / 19 both.
  - From scratch, `cells.toml` + `env.targets.wide_fraction = 0.3` (targets within ±150° for 30 %
    of the episodes) + the `base_step` observation: 11 / 19 (standard reach 0.9990 / 0.9965 /
    0.9980 / 0.9950 / 0.9965); with motion_time 0.2 and residual_magnitude 0.1 as well: 9 / 19.
  - + the `base_path_clear` observation: 12 / 19 (standard reach 0.9990 / 0.9980 / 0.9985 / 0.9970
    / 0.9960); seed 1: 10 / 19; wide_fraction 0.5: 12 / 19.
  - + motion_time 0.2 and residual_magnitude 0.1 (`recipes/process.toml`): 13 / 19, seed 1:
    12 / 19, weights 0.4 / 0.2: 12 / 19. The seed-0 run (`cw-G`, 3 M steps, 21 min on 2 cores
    shared with a second training) is `docs/results/process/` and the shipped policy: chosen among
    these runs by its count on the same four cells. Standard reach 0.9990 / 0.9980 / 0.9985 /
    0.9935 / 0.9960, collisions ≤ 0.1 %.
  - Why that policy still missed: on free segments whose joint line is clear (the joint-path
    controller reaches them collision-free) it added residuals of 0.3–0.6 on its largest axis to
    every step (× gain 2: up to a full step; logged on machine_tending / LR Mate, `before_window`,
    with `base_path_clear` = 1 throughout), costing 0.73 s where the line takes 0.23 s.
    `residual_magnitude` (0.1 × the mean squared action, ≈ 0.01 a step) is nothing against the
    progress terms.
  - `residual_on_clear_line` (the mean squared action, charged only on steps taken where
    `base_path_clear` read 1). From scratch on `process.toml`: weight 1: 14 / 19, weight 8:
    14 / 19. Fine-tuning `docs/results/process` with it (1.2 M steps at the precise phase, lr
    2e-4 → 5e-5): weight 1: 11 / 19; weight 8: **17 / 19** (seed 0), 15 / 19 (seed 1); weight 20:
    13 / 19; a second 1.2 M-step fine-tune of the weight-8 seed-0 policy: 15 / 19; with an extra
    term for the joint time beyond the base's step on clear lines (weight 2): 15 / 19 (dropped).
  - The weight-8 seed-0 fine-tune (trained again from the recipe it gave the same policy, the
    same 19 cycle-time ratios) was `docs/results/process-finetune/` and the shipped policy until
    the IK damping below. Its two misses both cross a singularity on a clear joint line
    (pick_and_place / GoFa `above_place`: the wrist, J5 through 0, 1.27×; seam / UR10e
    `above_seam_start`: the elbow, J3 through 0, 1.44×), where the small residual the policy
    still adds (0.1–0.3) swings the other joints out of step.
  - An observation of the singularity (tanh(σ_min / 0.1) of the tool Jacobian, linear rows over
    the reach), from scratch on `process.toml` and then the same fine-tune: 16 / 19 (seed 0: the
    two singular crossings met, three others missed) and 13 / 19 (seed 1). Not a gain; removed.
  - The misses' segments with a zero action (the base alone, through the same env and runtime):
    GoFa `above_place` 0.90 s, UR10e `above_seam_start` 1.22 s, the planner's 0.90 / 1.20 s (the
    policy: 1.55 / 2.10 s). The joint line is not the problem; the step IK is: it starts from the
    line's joints and iterates to the commanded pose, and near a singularity a residual of a few
    millimetres or degrees is a large joint motion (at the LR Mate's J5 = 0.02 rad a 5 mm / 2°
    command moved the joints 0.38 rad, median, in one step's 3 LM iterations).
  - Training on those crossings instead (options removed again): half the episodes steered to
    the drawn target configuration rather than the nearest solution, targets within ±200° for
    the wide 30 % (most such goals lie in another branch): fine-tuning the undamped shipped policy
    15 / 19, from `process` 14 / 19; with `motion_time` 0.5 as well 17 / 19, `motion_time` 0.5
    alone 17 / 19. A reward for the joint time a step takes beyond its base step's, relative to
    it, on clear lines (weight 1): 15 / 19, with the drawn goals 16 / 19. The seam / UR10e miss
    stayed at 1.3–1.6× in all of them.
  - A damping floor on the step IK (`env.ik_damping`, the λ_min of its LM iteration; 1e-6
    before): the singularity-robust, damped least-squares inverse, which tracks a command the
    arm can make only with a large joint motion partly, with a small one (at J5 = 0.02 rad: 0.04
    rad instead of 0.38; elsewhere a step stops about 0.6 mm short, made up by the next). On the
    undamped shipped policy's weights, at eval only: 0.001: 18 / 19; **0.01: 19 / 19**, standard
    reach 0.9995 / 0.9980 / 0.9980 / 0.9930 / 0.9930, collisions ≤ 0.15 %. Fine-tuned with it
    (`recipes/process-finetune.toml` with `env.ik_damping = 0.01`, the same 1.2 M steps from
    `docs/results/process`): **19 / 19** (seed 0; largest ratio 1.20×, seam / UR5e); seed 1:
    17 / 19 (machine_tending and seam on UR10e, 1.26× and 1.31×; at eval with 0.02 instead:
    19 / 19); the same fine-tune started from the undamped shipped policy: 19 / 19. The seed-0
    run is `docs/results/process-finetune/` and the shipped policy (trained again from the
    recipe: the same actor weights).
  - Held out (layouts no run was chosen on: every robot base moved, the planner run there too,
    `benchmarks/process_bar.py --run RUN --shift=DX,DY`): by (−3 cm, +4 cm) the shipped policy
    meets 16 / 18, the undamped one before it 14 / 18; by (+4 cm, −3 cm) 16 / 16 and 12 / 16.

Seeds move the count by 2–4 of 19 and every choice above was made by the count on the same four
cells, so the counts of the chosen runs are optimistic; what measurably helped is the wide moves
with the base observations (8–10 → 10–13), charging the residual on clear lines (→ 14–17), and
damping the step IK (→ 19 on seed 0, 17 on seed 1, 19 on the undamped policy's own weights).
"""

PAPER_FAITHFUL_HISTORY = """
## How recipes/paper-faithful.toml was built, and what limits it

The paper's formulation with only its unsaid choices made by us (recipes/paper-faithful.toml
lists them). `paper-faithful/` is that recipe trained for Table 2's budget (2 M steps, 25 envs;
49 iterations, 2 009 000 steps, 21.5 min on one core) and evaluated with the policy alone, 2 000
episodes per robot at 1 cm / 5°. It does **not** reach the paper's model A (success ≈ 1): 0.9295 /
0.9130 / 0.8940 on LR Mate / CRX / GoFa, 6–9 points short, with mean end errors of 1.7–3.9 cm
(failures included) and 2.8–3.4°, and 10–17 steps per episode (model A: 75).

What limits it, measured with the same eval (seed 1000, 2 000 episodes, 1 cm / 5°), LR Mate / CRX / GoFa:

- Obstacle collisions on the way: 5.1 / 5.8 / 8.3 % of the episodes collide (time-outs 2–3 %).
  A scripted policy that steps straight at the target (`benchmarks/target_step_baseline.py`,
  no learning) succeeds in 0.9535 / 0.9350 / 0.9155 with 4.2 / 5.7 / 7.6 % collisions: the trained
  policy is that straight-line reach, and the scenes where the straight path is blocked are
  where it fails.
- More budget alone does not lift it: the same recipe trained to 8 M steps (4× Table 2) gives
  0.9630 / 0.9345 / 0.9190 (collisions 3.3 / 5.1 / 7.0 %); its training success was flat at
  0.92–0.93 from 3 M steps on.
- Larger collision penalties break the learning: with the collision weights ×5 / ×10 (25 / 50)
  and a stronger proximity term, training success stayed below 0.06 after 3 M steps (the
  coarse phase's 83 % collisions teach the policy to stand still).
- Observing the env's collision probes (`direction_probes`, `action_probes`: would a step
  along ±x, ±y, ±z, the last step, or the step at the target collide) cuts the collisions to
  0.6 / 1.2 / 3.1 % at 2.05 M steps and 0.8 / 1.3 / 3.4 % at 3.03 M, but the success does not
  rise (0.8990 / 0.9200 / 0.9080, then 0.9230 / 0.9315 / 0.9160): time-outs take their place
  (6.9 / 5.6 / 5.1 % at 3 M). Of those, 40–60 % end within 3 cm and 15° of the target and about
  half have IK failures on the way: the incremental IK from the current joints cannot carry the
  tool the last centimetres (a configuration change, a joint limit), which is what the best
  recipe's joint-path base provides. The probes are therefore not in the faithful recipe.
- Dropping the joint velocity limit per step (`env.sim2real.limit_joint_velocity = false`, an unsaid
  choice) does not help: 0.9295 / 0.9035 / 0.8690 at 2 M steps without probes, 0.9155 / 0.9200 /
  0.8910 with them (time-outs still 6.5–7.6 %): the time-outs are not the velocity limit's.
- Smaller fine-phase steps (0.03 m / 10° instead of 0.06 m / 20°, 150-step episodes; both
  unsaid), 2 M steps: 0.9185 / 0.8990 / 0.8710, collisions 5.0 / 6.4 / 9.4 %, time-outs
  3.2 / 3.7 / 3.5 %, mean length 19 / 30 / 28 (`--set 'phases[1].max_translation_m=0.03' --set
  'phases[1].max_rotation_deg=10.0' --set env.episode_length=150`): slower steps do not teach
  the detours.
- More IK iterations per step (`--set env.ik_iterations=10` instead of 3, at eval, on the probe
  run's 3 M-step checkpoint): LR Mate 0.9230 → 0.9090, time-outs 8.1 %: the time-outs near the
  target are not the LM iteration count.

- Collisions penalized but not ending the episode (`--set 'terminations={}'`, an unsaid
  choice: the paper ends episodes on "severe" collisions only; the colliding step is refused,
  as every infeasible step is): training success 0.012 at 2 M steps, episodes 99 of 100 steps
  long. A policy that bumps an obstacle stays where it is and is charged again every step; it
  learns to stand still, as with the larger collision penalties.

So within Table 2's budget the target is out of reach by 6–9 points of success; no budget up to
8 M steps met it, and we have not found the budget at which this formulation does.
"""

HEADER = ("| model | robot | success rate | mean end distance (m) | mean end angle (deg) | mean episode length "
          "| collision rate | tolerances | episodes | eval file |")


def supervision(m: dict) -> str:
    """What ran beside the policy in an eval: the safety filter, the stall handover, or neither."""
    on = [name for key, name in (("safety_filter", "safety filter"), ("stall_handover", "stall handover"))
          if m.get(key)]
    if on:
        return " + " + " + ".join(on)
    off = [name for key, name in (("safety_filter", "safety filter"), ("stall_handover", "stall handover")) if key in m]
    return f", policy alone (no {', no '.join(off)})" if off else ""


def scenes_label(folder: str, doc: dict) -> str:
    """Which scenes an eval of a MIXED_SCENES folder ran on: the standard reach scenes (its
    `--set 'scenes={}'` evals) or its own training mix; "" for the other folders."""
    if folder not in MIXED_SCENES:
        return ""
    return ", standard reach scenes" if "scenes={}" in (doc.get("overrides") or []) else ", its own cell scene mix"


def rows() -> list[str]:
    out = [f"| {m} | {r} | {s} | {d} | {a} | {l} | {c} | – | – | Table 4 |" for m, r, s, d, a, l, c in PAPER_ROWS]
    for folder, label in FOLDERS.items():
        for path in sorted((HERE / folder / "eval").glob("*.json")) if (HERE / folder / "eval").is_dir() else []:
            doc = json.loads(path.read_text())
            trained = set(doc.get("robots_trained") or [])
            for robot_id, m in doc["robots"].items():
                seen = "trained on" if robot_id in trained or not trained else "never trained on"
                how = label + supervision(m) + scenes_label(folder, doc)
                out.append(
                    f"| {how} | {robot_id} ({seen}) | {m['success_rate']:.4f} | {m['final_distance_m']['mean']:.4f} "
                    f"| {m['final_angle_deg']['mean']:.3f} | {m['episode_length_mean']:.2f} | {m['collision_rate']:.4f} "
                    f"| {m['pos_tolerance_m'] * 1000:g} mm, {m['angle_tolerance_deg']:g}° | {m['episodes']} "
                    f"| `{path.relative_to(HERE)}` |")
    return out


def _side_by_side_column(folder: str, suffix: str) -> dict[str, str] | None:
    """One column of the side-by-side table: each metric as LR Mate / CRX / GoFa, or None when a
    robot's eval file is missing."""
    ms = []
    for robot in ROBOTS:
        path = HERE / folder / "eval" / f"{robot}-seed1000-n2000{suffix}.json"
        if not path.is_file():
            return None
        ms.append(json.loads(path.read_text())["robots"][robot])
    tol = {(m["pos_tolerance_m"], m["angle_tolerance_deg"]) for m in ms}
    return {
        "tolerances": " / ".join(f"{d * 1000:g} mm, {a:g}°" for d, a in sorted(tol)),
        "success": " / ".join(f"{m['success_rate']:.4f}" for m in ms),
        "distance": " / ".join(f"{m['final_distance_m']['mean']:.4f}" for m in ms),
        "angle": " / ".join(f"{m['final_angle_deg']['mean']:.2f}" for m in ms),
        "length": " / ".join(f"{m['episode_length_mean']:.1f}" for m in ms),
        "collision": " / ".join(f"{m['collision_rate']:.4f}" for m in ms),
        "episodes": " / ".join(str(m["episodes"]) for m in ms),
    }


def side_by_side() -> list[str]:
    """The paper's model A next to our paper recipe as written, the paper-faithful recipe and the
    best recipe: one column each, the three built-in robots in each cell."""
    cols = [(head, col) for head, folder, suffix in SIDE_BY_SIDE
            if (col := _side_by_side_column(folder, suffix)) is not None]
    heads = ["paper: best model A (Table 4)"] + [h for h, _ in cols]
    lines = ["## Side by side: the paper, its Table 2 as written, its formulation, our best", "",
             "Per cell: lrmate200id4s / crx10ia / gofa5, 2 000 episodes each, eval seed 1000; the paper's "
             "model A is one shared policy over its three robots (its tolerance and episode count are not "
             "published). The paper-faithful row is the paper's own formulation (plain task-space delta "
             "actions, coarse → fine phases, Table 2's PPO values and budget, the policy alone); the best "
             "recipe adds a joint-path residual base and, in its last column, eval-time runtime layers.", "",
             "| | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    rows = [("tolerances", "tolerances", "–"), ("success rate", "success", PAPER_A["success"]),
            ("mean end distance (m)", "distance", PAPER_A["distance"]),
            ("mean end angle (deg)", "angle", PAPER_A["angle"]),
            ("mean episode length", "length", PAPER_A["length"]),
            ("collision rate", "collision", PAPER_A["collision"]), ("episodes", "episodes", "–")]
    for label, key, paper in rows:
        lines.append(f"| {label} | {paper} | " + " | ".join(col[key] for _, col in cols) + " |")
    return lines

MOTION_HISTORY = """## MotionBenchMaker (issue 30): how the figures of docs/motion-benchmark.md came about

Problems 1–10 of each of the 7 UR5 scenarios (70), `taskspace bench motion ... --problems 1-10`
on the 2-core machine, unless a line says 1–90; problems 91–100 never run, the Panda never used.

- First run as imported (capsules flag a self-collision in every configuration of the MBM UR5;
  1-min load 5.4–11 from other work): policy 0 / 70, planner 17 / 70 (2.17 s median wall),
  joint line 0 / 70.
- A **diagnostic** pack with the two blinding pairs (`ee_link`–`wrist_2_link`,
  `base_link`–`upper_arm_link`) allowed — its checker skipped them too, so not a benchmark
  figure: shipped policy 8 / 70 (velocity timing), `recipes/motion.toml` 1.51 M steps 9 / 70
  (box 8); on the real pack both 0 / 70 (median final error 0.57 m / 107° and 0.52 m / 97°).
  Before dfc7222 the retimed spline overshot the ±π wrist limits by up to 3.3 mrad and was
  counted as colliding steps (shipped, diagnostic pack: 4 / 70 retimed against 8 / 70 velocity).
- The import rules of session 15 (the SRDF-partial pairs allowed when their meshes never touch,
  `base_link`–`upper_arm_link` an exact pair), quiet machine: shipped policy 8 / 70 (2.19 s per
  problem, batch 153 s), planner 23 / 70 (2.11 s), joint line 0 / 70; `recipes/motion.toml`
  1.51 M steps 9 / 70 (box 8 / 10, bookshelf_tall 1; 3.52 s per problem); shipped with 4
  rollouts (noise 0.3) 14 / 70 (10.5 s per problem beside a test suite).
- `recipes/motion.toml` with the MBM UR5 as a fifth training robot, 1.0 M steps from the
  1.51 M-step motion checkpoint (19 min, quiet machine; success on its mix 0.78, the MBM UR5
  0.63, its obstacle collisions 36 % early on): 6 / 70 (box 4, bookshelf_tall 1, table_pick 1),
  3.71 s per problem. Not kept.
- Problems 1–90 (630), shipped policy, `--controller all --workers 2`, nothing else running:
  policy 65 / 630 (box 38, bookshelf_small 15, tall 8, thin 4; tables and cage 0), 2.16 s per
  problem (batch 1 359 s); planner 291 / 630 (2.09 s median); joint line 13 / 630.
- The policy's paths checked on all Ray workers instead of in its batch's task: problems 1–5
  (35), `--controller policy --workers 2`, quiet machine, 3 min 20 s → 2 min 33 s wall in all
  (batch 70 s → 68 s), every figure but the wall times the same.
- Session 17, `--controller policy`, two runs at a time (one core each, so wall times are upper
  bounds), shipped policy, 1 rollout: the stall handover's line judged by the env's two-level
  verdict instead of the capsules (which touch a cage bar or box wall where the meshes do not):
  8 → 22 / 70 (bookshelf_small 3, tall 8, box 6, table_pick 5), 0.79 s per problem (the env now
  one robot over all problems: 2.19 s before); with an approach through poses back from the
  goal along the gripper's axis (`--rollout-approach`): 0.1 m 35 / 70 (1.19 s), 0.3 m (every
  0.1 m) 40 / 70 (1.05 s; table_under_pick 4, cage 0), 0.5 m 34 / 70 (1.21 s). With 4 rollouts
  (noise 0.3) and 0.3 m: 46 / 70 (bookshelf_small 8, tall 10, thin 9, box 9, cage 1,
  table_pick 5, table_under_pick 4), 4.05 s per problem. An approach of 0.1 m in an earlier
  experiment without the handover fix (a two-target process per problem): 8 → 14 / 70.
- The same commit's reach eval (standard scenes, 2 000 episodes, seed 1000): 0.9995 / 0.9980 /
  0.9990 / 0.9930 / 0.9935 (LR Mate, CRX, GoFa, UR5e, UR10e; before 0.9995 / 0.9980 / 0.9990 /
  0.9930 / 0.9940); the process bar (`benchmarks/process_bar.py --run tscli/data/policy`)
  13 / 19, line for line the same as at the commit before (8c24bff).
- Problems 1–90 (630) with the defaults of f53c085 (1 rollout, 0.3 m approach), `--controller
  all --workers 2`, nothing else running, 42 min wall: policy 339 / 630 (bookshelf_small 64,
  tall 69, thin 77, box 54, table_pick 54, table_under_pick 21, cage 0), 1.13 s per problem
  (batch 713 s); planner 287 / 630 (2.09 s median); joint line 13 / 630.
- `benchmarks/motion_batch.py --problems 1-3 --approach 0.3` (21 problems, quiet machine): the
  env as one robot over all problems 30.0 s against 66.6 s with one robot per problem (2.2×),
  the same steps on 19 of 21 problems, 11 goals reached in both.
- Levers tried on problems 1–10 after that run (two at a time, one core each): three episodes per
  segment instead of two (`POLICY_EPISODES = 3` in a worktree of b573347, not shipped): 44 / 70
  (bookshelf_small 8, tall 9, thin 9, box 8, table_pick 5, table_under_pick 5), 1.43 s per
  problem; `--rollouts 2` (noise 0.3): 41 / 70, 2.08 s; the shipped defaults 40 / 70, 1.05 s.
- Session 18: the MBM UR5's joints run at 0.5 rad/s (its URDF), so the policy controller's IK
  steps, clamped to velocity × control period as in training, moved at most 0.05 rad a step
  (the training robots 0.2–1.6 rad): an IK failure on every step, and in box 11 the policy
  pushing into a wall with every step refused from step 100 on. The cell env no longer clamps
  (its path is retimed afterwards; a gofa5 with joints ten times slower takes the same steps,
  tests/test_policy_rollouts.py): problems 1–10 40 → 46 / 70 (1.08 s per problem), 11–20 39 → 47
  (1.22 s), two at a time, one core each. On top of it, not shipped (two at a time): three
  episodes per segment 46 and 47 (the third repeats the second step for step; 1.40 / 1.42 s);
  the second episode aimed at the next approach axis 46 and 47 (other paths on 42 failures,
  none solved); the runtime layers reset at every placement (a handover no longer carries into
  the next waypoint or target) 44 and 46. The process bar 13 / 19, line for line as before; the
  reach eval does not use the cell env.
- Problems 1–90 with the defaults of 43a4df9, `--controller all --workers 2`, nothing else
  running, 49 min wall: policy 419 / 630 (bookshelf_small 76, tall 80, thin 83, box 73,
  table_pick 74, table_under_pick 33, cage 0), 1.14 s per problem (batch 719 s), median retimed
  cycle time of its solved problems 36.7 s (46.6 s at f53c085); planner 276 / 630 (47, 22, 14,
  62, 68, 63, 0), 2.09 s median; joint line 13 / 630.
"""


def main() -> None:
    text = "\n".join([
        "# Results",
        "",
        "Generated by `docs/results/build_table.py` from the eval JSON files committed next to it;",
        "each folder is a run folder that `taskspace eval --run FOLDER` and `taskspace report FOLDER` accept.",
        "The paper did not publish its success tolerance, episode count or collision rates.",
        "",
        *side_by_side(),
        "",
        "## Every eval file",
        "",
        HEADER,
        "|" + "|".join(["---"] * (HEADER.count("|") - 1)) + "|",
        *rows(),
        NOTES,
        PROCESS_HISTORY,
        PAPER_FAITHFUL_HISTORY,
        BEST_HISTORY,
        MOTION_HISTORY,
    ])
    (HERE / "README.md").write_text(text)
    print(f"wrote {HERE / 'README.md'}")


if __name__ == "__main__":
    main()
