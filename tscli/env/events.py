"""The feasibility events of a step (a dependency-free constant the MDP terms share)."""

EVENT_KINDS = ("self_collision", "obstacle_collision", "tool_collision", "workspace_violation",
               "joint_limit", "ik_failure")
"""Feasibility events, in the order used by flags, penalties and metrics."""
