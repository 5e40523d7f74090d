"""taskspace: one task-space RL policy for many industrial robots."""

__version__ = "0.1.0"
