"""The paper's Table 4 (final evaluation of its two best policies), printed beside ours in reports.

The paper (section 5) reports these four figures per model and no success tolerance, no episode
count and no feasibility rates ("not separately logged").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table 4.

    Attributes:
        model: the paper's model name.
        success_rate: as printed ("~1" for model A is kept as its text).
        final_distance_m, final_angle_deg: mean final pose errors.
        episode_length: mean episode length (steps).
    """

    model: str
    success_rate: str
    final_distance_m: float
    final_angle_deg: float
    episode_length: float


PAPER_TABLE4 = (
    PaperRow("paper: best model A", "~1", 0.0082, 5.5473, 74.9877),
    PaperRow("paper: best model B", "0.9995", 0.0285, 12.8671, 148.6766),
)
