"""The notes" feature-tracking scenario: a textured disc rotating about its centre, and its exact tracks."""

from __future__ import annotations

import numpy as np

from ..._validate import check_number
from .builder import builder, common
from .render import camera_matrix, render
from .textures import fit, load_photo, tinted
from .types import RotatingObjectExtras, Scene, Sprite

__all__ = ["rotating_object", "rotating_object_tracks"]


@builder
def rotating_object(n_frames=30, size=(240, 320), *, degrees_per_frame=3.0, noise=0.0, flicker=0.0, shake=0.0,
                    seed=0, fps=25.0) -> Scene:
    """The notes' feature-tracking scenario: a textured disc rotating about its centre.

    A disc cut from ``astronaut`` (radius ``0.35 min(H, W)``, centred in the frame at
    ``((W - 1) / 2, (H - 1) / 2)``) rotates by ``degrees_per_frame`` each frame
    (counter-clockwise on screen for positive values) in front of a static ``brick``
    wall. :func:`rotating_object_tracks` gives the exact trajectories of points on it.

    Extra ground truth (:class:`RotatingObjectExtras`): ``extra["center"]`` (2,) and ``extra["radius"]`` of the disc,
    ``extra["angle"]`` (T,) its rotation in each frame.
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, shake, seed)
    degrees_per_frame = check_number(degrees_per_frame, "degrees_per_frame", low=-90.0, high=90.0)
    background = tinted(fit(load_photo("brick"), (H, W)), (0.55, 0.7, 0.95))
    radius = 0.35 * min(H, W)
    d = 2 * int(np.ceil(radius)) + 1
    photo = load_photo("astronaut")
    texture = fit(photo[20:300, 100:380], (d, d))  # the face and helmet: corners for a tracker
    yy, xx = np.mgrid[0:d, 0:d]
    r = np.hypot(xx - (d - 1) / 2, yy - (d - 1) / 2)
    alpha = np.clip(radius + 0.5 - r, 0.0, 1.0).astype(np.float32)  # anti-aliased rim
    center = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
    angle = degrees_per_frame * np.arange(T, dtype=np.float64)
    disc = Sprite(texture, alpha, center, "disc", depth=0.0, angle=angle)
    scene = render(background, [disc], T, name="rotating_object", fps=fps, **nuisance)
    scene.extra = RotatingObjectExtras(**scene.extra, center=center, radius=radius, angle=angle)
    return scene


def rotating_object_tracks(scene: Scene, points) -> np.ndarray:
    """Exact trajectories of points on the disc of :func:`rotating_object`.

    A point ``p`` (x, y) on the disc in the reference view at frame 0 is at
    ``A_t (R(angle_t) (p - c) + c)`` in frame ``t``, with ``c`` the disc centre,
    ``R`` the on-screen counter-clockwise rotation and ``A_t`` the camera transform.

    Parameters
    ----------
    scene : Scene
        Made by :func:`rotating_object`.
    points : array_like (N, 2)
        (x, y) positions on the object in frame 0 *as rendered without shake* (the
        reference view; with no shake that is frame 0 itself).

    Returns
    -------
    ndarray (T, N, 2) float64
    """
    if not isinstance(scene, Scene) or "angle" not in scene.extra or scene.name != "rotating_object":
        raise TypeError("scene must be a Scene made by rotating_object()")
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2) (x, y rows), got {points.shape}")
    center, angle = scene.extra["center"], np.asarray(scene.extra["angle"])
    theta = np.deg2rad(angle - angle[0])
    a, b = np.cos(theta)[:, None], np.sin(theta)[:, None]
    dx, dy = points[:, 0] - center[0], points[:, 1] - center[1]
    rotated = np.stack([a * dx + b * dy + center[0], -b * dx + a * dy + center[1]], axis=-1)
    A = camera_matrix(scene.camera, scene.size)
    return np.einsum("tij,tnj->tni", A[:, :, :2], rotated) + A[:, None, :, 2]
