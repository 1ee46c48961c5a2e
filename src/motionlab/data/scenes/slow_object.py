"""A failure case for frame differencing: a large uniform object moving slowly."""

from __future__ import annotations

import numpy as np

from ..._validate import check_number, check_size
from .builder import builder, common, line_path
from .render import render
from .textures import fit, load_photo, tinted
from .types import Scene, Sprite

__all__ = ["slow_object"]


@builder
def slow_object(n_frames=30, size=(240, 320), *, speed=1.0, object_size=None, color=(60, 140, 220), noise=0.0,
                flicker=0.0, shake=0.0, seed=0, fps=25.0) -> Scene:
    """A failure case for frame differencing: a large uniform object moving slowly.

    A uniformly coloured rectangle (default ``0.4 H x 0.35 W``, i.e. 96 x 112 at
    240 x 320) moves right by ``speed`` px/frame (default 1) over a textured gravel
    background. Between consecutive frames only a ``speed``-wide strip at its leading
    and trailing edges changes: the difference image of its interior is empty
    ("hollow"), although the whole object moves.

    ``object_size`` is (h, w) in pixels; ``color`` is BGR.
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, shake, seed)
    speed = check_number(speed, "speed")
    if object_size is None:
        oh, ow = round(0.4 * H), round(0.35 * W)
    else:
        oh, ow = check_size(object_size, "object_size", minimum=1)
    if not isinstance(color, (tuple, list)) or len(color) != 3 or not all(0 <= c <= 255 for c in color):
        raise ValueError(f"color must be a BGR triple of values in [0, 255], got {color!r}")
    background = tinted(fit(load_photo("gravel"), (H, W)), (0.7, 0.7, 0.7), offset=30)
    texture = np.empty((oh, ow, 3), np.uint8)
    texture[:] = color
    start = (0.15 * W + (ow - 1) / 2, (H - 1) / 2)
    path = line_path(start, (speed, 0.0), 0.0, T)
    sprite = Sprite(texture, np.ones((oh, ow), bool), path, "object")
    return render(background, [sprite], T, name="slow_object", fps=fps, **nuisance)
