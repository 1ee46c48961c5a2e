"""A player crossing a grass field along a smooth curve with changing speed, optionally behind a billboard."""

from __future__ import annotations

import cv2
import numpy as np

from .builder import builder, common
from .render import LAYOUT, render
from .textures import ellipse_alpha, fit, load_photo, modulated, tinted
from .types import FieldExtras, Scene, Sprite

__all__ = ["field"]

WHITE = (235, 235, 235)


@builder
def field(n_frames=80, size=(240, 320), *, occlusion=True, noise=0.0, flicker=0.0, shake=0.0, seed=0,
          fps=25.0) -> Scene:
    """A player crossing a grass field along a smooth curve with changing speed.

    The player (a small textured elliptical blob, id 1) follows a cubic Bezier curve
    from the left to the right of the field; its parameter is
    ``s(tau) = tau - 0.6 sin(2 pi tau) / (2 pi)``, ``tau = t / (T - 1)``, so it
    speeds up and slows down smoothly. With ``occlusion``, a static billboard (a photo
    on a white frame, not an object) stands on the path at mid-clip and hides the
    player for a stretch of frames (``occluded`` says which).

    Extra ground truth (:class:`FieldExtras`): ``extra["velocity"]`` (T, 2) the player's true
    velocity (px/frame, reference view, derivative of the curve).
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, shake, seed, minimum=64)
    if not isinstance(occlusion, (bool, np.bool_)):
        raise TypeError(f"occlusion must be a bool, got {type(occlusion).__name__}")
    rng = np.random.default_rng([nuisance["seed"], LAYOUT])
    background = tinted(fit(load_photo("grass"), (H, W)), (0.35, 0.8, 0.4), offset=10)
    cv2.line(background, (W // 2, 0), (W // 2, H - 1), WHITE, 2)
    cv2.circle(background, (W // 2, H // 2), round(0.18 * H), WHITE, 2)
    cv2.rectangle(background, (1, 1), (W - 2, H - 2), WHITE, 2)
    path, velocity = _player_path(rng, T, (H, W))
    ph, pw = max(6, round(0.1 * H)), max(5, round(0.06 * W))
    texture = modulated(rng, (40, 40, 210), (ph, pw), photo="astronaut", depth=0.45)
    texture[: max(2, ph // 4)] = (110, 150, 200)  # head
    player = Sprite(texture, ellipse_alpha(ph, pw), path, "player", depth=0.0)
    occluders, regions = [], {}
    if occlusion:
        billboard, regions["billboard"] = _billboard(path[T // 2], (H, W))
        occluders.append(billboard)
    scene = render(background, [player], T, occluders=occluders, name="field", fps=fps, **nuisance)
    scene.regions = regions
    scene.extra = FieldExtras(**scene.extra, velocity=velocity)
    return scene


def _bezier(control: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Cubic Bezier curve through 4 control points (4, 2) at parameters s (T,)."""
    s = s[:, None]
    return ((1 - s) ** 3 * control[0] + 3 * (1 - s) ** 2 * s * control[1] + 3 * (1 - s) * s ** 2 * control[2]
            + s ** 3 * control[3])


def _player_path(rng, T, size) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2) positions along the randomly perturbed curve and (T, 2) their exact velocity."""
    H, W = size
    control = np.array([[0.08 * W, 0.78 * H], [0.35 * W, 0.05 * H], [0.65 * W, 0.95 * H], [0.92 * W, 0.22 * H]])
    control += rng.uniform(-0.04, 0.04, size=(4, 2)) * (W, H)
    tau = np.arange(T) / (T - 1)
    s = tau - 0.6 * np.sin(2 * np.pi * tau) / (2 * np.pi)
    path = _bezier(control, s)
    ds_dt = (1 - 0.6 * np.cos(2 * np.pi * tau)) / (T - 1)
    d_curve = (3 * (1 - s) ** 2)[:, None] * (control[1] - control[0]) + (6 * (1 - s) * s)[:, None] * (
        control[2] - control[1]) + (3 * s ** 2)[:, None] * (control[3] - control[2])
    return path, d_curve * ds_dt[:, None]


def _billboard(position, size) -> tuple[Sprite, tuple[int, int, int, int]]:
    """A photo on a white frame centred near ``position``, and its rectangle (x, y, w, h)."""
    H, W = size
    bh, bw = round(0.26 * H), round(0.2 * W)
    board = fit(load_photo("rocket"), (bh, bw))
    board[:3], board[-3:], board[:, :3], board[:, -3:] = 250, 250, 250, 250
    # Top-left corner on a whole pixel, so that the billboard's edges are crisp (no half-covered pixels).
    x, y = np.round(position - ((bw - 1) / 2, (bh - 1) / 2)).astype(int)
    center = (x + (bw - 1) / 2, y + (bh - 1) / 2)
    return Sprite(board, np.ones((bh, bw), bool), center, "billboard"), (int(x), int(y), bw, bh)
