"""Random numbers for scene sampling: one shared generator stream, or a stream per episode.

The scene samplers (`tscli.env.target_pool`, `tscli.env.scenes`) draw through a `SceneDraws`, one row per episode:

    GeneratorDraws(generator)           every row from one `torch.Generator`, in call order
                                        (training: the draws of an episode depend on which
                                        other envs reset in the same step)
    EpisodeDraws(keys, "targets")       row i from keys[i] alone (`env.episode_seeds`: the
                                        scene of an episode depends only on the seed, the robot
                                        and the episode's index)

`EpisodeDraws` is counter-based: the value of element j of the c-th call on row i is a hash of
(keys[i], stream, c, j) (splitmix64's mixer on int64 tensors, wrapping arithmetic), so a row's
numbers are the same whichever other rows share the batch. A sampler that draws in rounds
(rejection sampling) makes the same sequence of calls for every row still open, so a row's c-th
call is its c-th draw wherever it runs.
"""

from __future__ import annotations

import math
import zlib
from typing import Protocol

import torch

_M64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_C1 = 0xBF58476D1CE4E5B9
_C2 = 0x94D049BB133111EB


def _signed(x: int) -> int:
    """The int64 with the bit pattern of the 64-bit unsigned x."""
    x &= _M64
    return x - (1 << 64) if x >= 1 << 63 else x


def _lsr(x: torch.Tensor, s: int) -> torch.Tensor:
    """Logical right shift of int64 bit patterns (torch's `>>` is arithmetic)."""
    return (x >> s) & ((1 << (64 - s)) - 1)


def mix64(x: torch.Tensor) -> torch.Tensor:
    """splitmix64's output mixer, element-wise on int64 tensors (any shape, wrapping arithmetic)."""
    x = x + _signed(_GOLDEN)
    x = (x ^ _lsr(x, 30)) * _signed(_C1)
    x = (x ^ _lsr(x, 27)) * _signed(_C2)
    return x ^ _lsr(x, 31)


def mix_int(x: int) -> int:
    """`mix64` of one Python int (returned as the int64 value)."""
    return int(mix64(torch.tensor([_signed(x)], dtype=torch.int64))[0])


def name_code(name: str) -> int:
    """A stable 32-bit code of a name (CRC-32; Python's `hash` of a str changes per process)."""
    return zlib.crc32(name.encode("utf-8"))


def episode_keys(seed: int, robot_id: str, episode: torch.Tensor) -> torch.Tensor:
    """Keys (m,) int64 of episodes `episode` (m,) long of robot `robot_id` under scene seed `seed`."""
    base = mix_int(mix_int(int(seed)) ^ name_code(robot_id))
    return mix64(base + episode.to(torch.int64) * _signed(_GOLDEN))


class SceneDraws(Protocol):
    """Uniform, normal and integer draws with one row per episode; each returns (len(rows), *shape)."""

    def rand(self, rows: torch.Tensor, *shape: int) -> torch.Tensor: ...

    def randn(self, rows: torch.Tensor, *shape: int) -> torch.Tensor: ...

    def randint(self, low: int, high: int, rows: torch.Tensor, *shape: int) -> torch.Tensor: ...


class GeneratorDraws:
    """Every row from one `torch.Generator`, in call order: `rand(rows, a, b)` is
    `torch.rand(len(rows), a, b, generator=g)`, the call the samplers made before draws existed."""

    def __init__(self, generator: torch.Generator):
        self.generator = generator

    def rand(self, rows: torch.Tensor, *shape: int) -> torch.Tensor:
        return torch.rand(len(rows), *shape, generator=self.generator)

    def randn(self, rows: torch.Tensor, *shape: int) -> torch.Tensor:
        return torch.randn(len(rows), *shape, generator=self.generator)

    def randint(self, low: int, high: int, rows: torch.Tensor, *shape: int) -> torch.Tensor:
        return torch.randint(low, high, (len(rows), *shape), generator=self.generator)


class EpisodeDraws:
    """Row i's numbers from keys[i], the stream name and the call count alone (see the module docstring).

    Attributes:
        keys: (m,) int64 per-episode keys (`episode_keys`), mixed with the stream name.
        calls: calls made so far (all rows share the count).
    """

    def __init__(self, keys: torch.Tensor, stream: str):
        self.keys = mix64(keys.to(torch.int64) ^ name_code(stream))
        self.calls = 0

    def _bits(self, rows: torch.Tensor, count: int) -> torch.Tensor:
        """(len(rows), count) int64 hashes of the next call."""
        call = self.calls
        self.calls += 1
        j = torch.arange(count, dtype=torch.int64) + (call << 32)
        return mix64(self.keys[rows][:, None] + j[None] * _signed(_GOLDEN))

    def rand(self, rows: torch.Tensor, *shape: int) -> torch.Tensor:
        """Uniform in [0, 1), float32, multiples of 2^-24."""
        n = math.prod(shape)
        u = _lsr(self._bits(rows, n), 40).to(torch.float32) * 2.0 ** -24
        return u.reshape(len(rows), *shape)

    def randn(self, rows: torch.Tensor, *shape: int) -> torch.Tensor:
        """Standard normal, float32 (Box-Muller in float64 on two 53-bit uniforms per value)."""
        n = math.prod(shape)
        bits = _lsr(self._bits(rows, 2 * n), 11).to(torch.float64) * 2.0 ** -53
        u1, u2 = 1.0 - bits[:, :n], bits[:, n:]  # u1 in (0, 1]
        z = torch.sqrt(-2.0 * torch.log(u1)) * torch.cos(2.0 * math.pi * u2)
        return z.to(torch.float32).reshape(len(rows), *shape)

    def randint(self, low: int, high: int, rows: torch.Tensor, *shape: int) -> torch.Tensor:
        """Integers in [low, high), int64."""
        if high <= low:
            raise ValueError(f"randint: empty range [{low}, {high})")
        n = math.prod(shape)
        return (low + _lsr(self._bits(rows, n), 1) % (high - low)).reshape(len(rows), *shape)
