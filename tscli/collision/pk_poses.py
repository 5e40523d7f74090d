"""Link poses from pytorch-kinematics, for the FCL reference, tests and benchmarks.

`tscli.kinematics` (the fused FK) is the fast path the env uses; this module is the plain
reference: every frame of the serial chain base_link → tool_link, float64 by default.
"""

from __future__ import annotations

import pytorch_kinematics as pk
import torch

from tscli.robots.pack import RobotPack


class PkLinkPoses:
    """Batched FK of all chain frames with pytorch-kinematics.

    Attributes:
        link_names: frame names, chain order (base → tool); the L axis of the output.
        chain: the pytorch-kinematics serial chain.
    """

    def __init__(self, pack: RobotPack, dtype: torch.dtype = torch.float64, device: torch.device | str = "cpu"):
        text = pack.urdf.read_text()
        self.chain = pk.build_serial_chain_from_urdf(text, pack.tool_link, pack.base_link).to(dtype=dtype, device=device)
        self.link_names: tuple[str, ...] = tuple(self.chain.get_frame_names(exclude_fixed=False))
        self.dtype = dtype
        self.device = torch.device(device)

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        """Frames of `link_names` in the base frame (B, L, 4, 4) for joints q (B, dof)."""
        poses = self.chain.forward_kinematics(q.to(self.device, self.dtype), end_only=False)
        return torch.stack([poses[name].get_matrix() for name in self.link_names], dim=1)
