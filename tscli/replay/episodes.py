"""`taskspace eval --html FILE`: the recorded evaluation episodes of each robot in one 3-D file.

    html = episodes_replay({"crx10ia": (pack, env_cfg, [EpisodeTrajectory, ...])}, clearance_m=0.01)

Each robot stands in its own spot, side by side along y (`SPACING` reaches apart), and plays its
recorded episodes (`tscli.eval.trajectory`, the first episode of a few envs) one after the
other, one control period per step, `GAP_S` between episodes. An episode's obstacles (red), its
target (a named frame: robot, episode, outcome) and its TCP trace are shown only while it plays
(node `robots/ROBOT/episodeK`). Its steps are checked again here with the robot's runtime of the
eval (`RobotRuntime.check`: the env's floor, tool and obstacles): a blocked step (collision,
floor, joint limits) is red, a step whose clearance to the obstacles is below `clearance_m`
magenta, on the trace and on the robot while it is there.
"""

from __future__ import annotations

import numpy as np
import torch

from tscli.collision.obstacles import Obstacles
from tscli.replay.meshes import link_visuals
from tscli.replay.scene import Recording
from tscli.replay.simulation import CONTROLLER_RGB, flag_rgb, step_flags, trace_segments, view

SPACING = 2.2
"""Distance between two robots' bases (× the larger reach)."""
GAP_S = 0.5
HOLD_S = 1.0


def episode_flags(runtime, traj, clearance_m: float) -> np.ndarray:
    """(T + 1,) flags (`step_flags`) of an episode's joints, checked against its own obstacles."""
    from tscli.simulate.setup import blocked

    q = torch.as_tensor(traj.q, dtype=torch.float32)
    obstacles = Obstacles(torch.as_tensor(traj.obstacle_kind, dtype=torch.int64)[None],
                          torch.as_tensor(traj.obstacle_pose, dtype=torch.float32)[None],
                          torch.as_tensor(traj.obstacle_size, dtype=torch.float32)[None],
                          torch.as_tensor(traj.obstacle_valid, dtype=torch.bool)[None]).expand(q.shape[0])
    report, _ = runtime.check(q, obstacles)
    c = report.obstacle_clearance
    clearance = c.amin(dim=1).numpy() if c is not None and c.shape[1] else np.full(q.shape[0], np.inf)
    return step_flags(blocked(report).numpy(), clearance, clearance_m)


def outcome_text(outcome: dict) -> str:
    if not outcome:
        return ""
    if outcome.get("success"):
        return "success"
    for key in ("self_collision", "obstacle_collision", "tool_collision", "collision", "ik_failure",
                "workspace_violation", "joint_limit"):
        if outcome.get(key):
            return key.replace("_", " ")
    return "timeout"


def episodes_replay(robots: dict, clearance_m: float = 0.01) -> str:
    """The HTML text (see the module docstring).

    Args:
        robots: robot id → (pack, env config of its eval, its recorded `EpisodeTrajectory` list).
    """
    from tscli.env.robot_runtime import RobotRuntime

    reach = max((p.datasheet.reach_measured_m or p.datasheet.reach_m for p, _, _ in robots.values()), default=1.0)
    with Recording() as rec:
        keypoints, plays = [], []
        for k, (rid, (pack, cfg, trajectories)) in enumerate(robots.items()):
            base = np.eye(4)
            base[1, 3] = k * SPACING * reach
            runtime = RobotRuntime.build(pack, slice(0, 1), cfg)
            kin = runtime.kinematics
            links = tuple(kin.link_names)
            tool = runtime.collision.tool
            tool_link = tool.link or pack.tool_link
            node = rec.robot(f"robots/{rid}/arm", link_visuals(pack, links), links, base,
                             tool=(tool_link, [(c.p0, c.p1, c.radius) for c in tool.capsules]))
            rec.label(f"robots/{rid}/arm/{links[0]}/name", rid, (0.0, 0.0, -0.02))
            keypoints.append(base[None, :3, 3] + np.array([[0.0, 0.0, 0.6 * reach]]))
            episodes = []
            for e, traj in enumerate(trajectories):
                group = f"robots/{rid}/episode{e}"
                handle = rec.group(group, base, visible=(e == 0))
                for j, (kind, pose, size, valid) in enumerate(zip(traj.obstacle_kind, traj.obstacle_pose,
                                                                   traj.obstacle_size, traj.obstacle_valid)):
                    if valid:
                        rec.obstacle(f"{group}/obstacle{j}", int(kind), pose, size)
                rec.target(f"{group}/target", f"{rid} episode {e + 1}: {outcome_text(traj.outcome)}", traj.target)
                flags = episode_flags(runtime, traj, clearance_m)
                with torch.no_grad():
                    poses = kin.link_poses(torch.as_tensor(traj.q, dtype=kin.dtype)).double().numpy()
                tcp = poses[:, links.index(tool_link), :3, 3] if tool_link in links else traj.tool[:, :3, 3]
                if len(tcp) > 1:
                    seg, colors = trace_segments(tcp, flags, CONTROLLER_RGB["policy"])
                    rec.lines(f"{group}/trace", seg, colors)
                if (flags > 0).any():
                    rec.points(f"{group}/flagged", tcp[flags > 0],
                               np.array([flag_rgb(int(f)) for f in flags[flags > 0]], dtype=np.uint8))
                episodes.append((handle, poses, flags))
            plays.append((node, episodes, float(cfg.control_period_s)))
        pos, look = view(np.concatenate(keypoints) if keypoints else np.zeros((1, 3)))
        rec.camera(pos, look)
        rec.floor(0.0, look[:2], max(3.0, (len(robots) + 1) * SPACING * reach))
        # one timeline: per robot, its episodes back to back; a frame per control period
        period = min((p for _, _, p in plays), default=0.05)
        timelines = []
        for node, episodes, p in plays:
            events, t = [], 0.0
            for e, (handle, poses, flags) in enumerate(episodes):
                for i in range(len(poses)):
                    events.append((t + i * p, e, i))
                t += (len(poses) - 1) * p + GAP_S
            timelines.append(events)
        end = max((ev[-1][0] for ev in timelines if ev), default=0.0)
        frame_count = int(np.ceil(end / period - 1e-9)) + 1
        cursor = [0] * len(plays)
        shown = [-1] * len(plays)
        for f in range(frame_count):
            t = min(f * period, end)
            for r, ((node, episodes, _), events) in enumerate(zip(plays, timelines)):
                while cursor[r] + 1 < len(events) and events[cursor[r] + 1][0] <= t + 1e-9:
                    cursor[r] += 1
                if not events:
                    continue
                _, e, i = events[cursor[r]]
                if e != shown[r]:
                    if shown[r] >= 0:
                        episodes[shown[r]][0].visible = False
                    episodes[e][0].visible = True
                    shown[r] = e
                node.move(episodes[e][1][i])
                node.tint(flag_rgb(int(episodes[e][2][i])))
            rec.sleep(period if f + 1 < frame_count else HOLD_S)
        return rec.html()
