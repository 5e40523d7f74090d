"""Writing rendered frames: PNG snapshots and animated GIFs (Pillow)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image

from tscli.pybullet.errors import SimError


def _image(array: np.ndarray) -> Image.Image:
    a = np.asarray(array)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise SimError(f"an image must be (H, W, 3) uint8, got shape {a.shape} dtype {a.dtype}")
    return Image.fromarray(a, mode="RGB")


def save_png(array: np.ndarray, path: str | Path) -> Path:
    """Write an (H, W, 3) uint8 image to `path` (parent folders are created); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    _image(array).save(out, format="PNG")
    return out


def write_gif(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10.0, loop: int = 0) -> Path:
    """Write frames (each (H, W, 3) uint8, same size) as an animated GIF at `fps`; returns the path.

    Colours are quantised to one adaptive palette per frame (Pillow); `loop=0` repeats forever.
    """
    if not frames:
        raise SimError("write_gif needs at least one frame")
    if fps <= 0:
        raise SimError(f"fps must be > 0, got {fps}")
    images = [_image(f) for f in frames]
    if any(im.size != images[0].size for im in images):
        raise SimError("write_gif: every frame must have the same size")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    palettes = [im.quantize(colors=255, method=Image.Quantize.MEDIANCUT) for im in images]
    palettes[0].save(out, format="GIF", save_all=True, append_images=palettes[1:],
                     duration=max(1, int(round(1000.0 / fps))), loop=loop, disposal=2)
    return out
