"""A failure case for frame differencing: a car that drives in, stops and stays."""

from __future__ import annotations

import numpy as np

from ..._validate import check_number, check_positive_int
from .builder import builder, common
from .render import LAYOUT, render
from .textures import CAR_COLORS, car_sprite, fit, load_photo, tinted
from .types import Scene, Sprite

__all__ = ["stopping_object"]


@builder
def stopping_object(n_frames=40, size=(240, 320), *, speed=4.0, stop_frame=None, noise=0.0, flicker=0.0, shake=0.0,
                    seed=0, fps=25.0) -> Scene:
    """A failure case for frame differencing: a car that drives in, stops and stays.

    The car moves right by ``speed`` px/frame until frame ``stop_frame`` (default
    ``n_frames // 2``) and then stands still: from then on it vanishes from the
    difference of consecutive frames, although it is still there (``extra["moving"]``
    says when it moves).
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, shake, seed)
    speed = check_number(speed, "speed")
    stop_frame = T // 2 if stop_frame is None else check_positive_int(stop_frame, "stop_frame", minimum=0)
    if stop_frame > T - 1:
        raise ValueError(f"stop_frame must be <= n_frames - 1 = {T - 1}, got {stop_frame}")
    rng = np.random.default_rng([nuisance["seed"], LAYOUT])
    background = tinted(fit(load_photo("gravel"), (H, W)), (0.55, 0.55, 0.58), offset=25)
    length, width = max(8, round(0.22 * W)), max(5, round(0.14 * H))
    texture, alpha = car_sprite(rng, length, width, CAR_COLORS[0])
    t = np.minimum(np.arange(T), stop_frame).astype(np.float64)
    path = np.stack([0.1 * W + (length - 1) / 2 + speed * t, np.full(T, (H - 1) / 2)], axis=1)
    return render(background, [Sprite(texture, alpha, path, "car")], T, name="stopping_object", fps=fps,
                  **nuisance)
