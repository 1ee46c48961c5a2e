r"""The renderer: sprites over a background, through a camera, with flicker and noise, and exact ground truth.

:func:`render` makes every scene but ``shaky_camera`` (which samples a photograph directly); the
geometry it shares with the rest of the course (:func:`camera_matrix`, :func:`boxes_from_masks`)
is here too.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..._validate import as_image, check_number, check_positive_int, check_seed, check_size
from .types import Extras, Scene, Sprite

__all__ = ["render", "camera_matrix", "boxes_from_masks"]

# Random streams: one per kind of randomness, so that switching one on leaves the others unchanged.
LAYOUT, SHAKE, FLICKER, NOISE = 0, 1, 2, 3
# render(shake=s): translation jitter uniform in [-s, s] px and rotation in [-s * this, s * this] degrees.
SHAKE_DEGREES_PER_PIXEL = 0.25
# An object is "occluded" in a frame when more than this fraction of its in-frame footprint is hidden.
OCCLUDED_FRACTION = 0.5


# --------------------------------------------------------------------------- argument checks


def check_nuisances(noise, flicker, shake) -> tuple[float, float, float]:
    noise = check_number(noise, "noise", low=0.0)
    flicker = check_number(flicker, "flicker", low=0.0, high=1.0, high_inclusive=False)
    shake = check_number(shake, "shake", low=0.0)
    return noise, flicker, shake


def _check_sprite(sprite, name: str, n_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(sprite, Sprite):
        raise TypeError(f"{name} must be a Sprite, got {type(sprite).__name__}")
    texture = as_image(sprite.texture, f"{name}.texture", ndim=(3,), dtypes=(np.uint8,))
    if texture.shape[2] != 3:
        raise ValueError(f"{name}.texture must have shape (h, w, 3) (BGR), got {texture.shape}")
    alpha = np.asarray(sprite.alpha)
    if alpha.shape != texture.shape[:2]:
        raise ValueError(f"{name}.alpha must have shape {texture.shape[:2]} (the texture's), got {alpha.shape}")
    alpha = alpha.astype(np.float32)
    if alpha.size and (alpha.min() < 0 or alpha.max() > 1):
        raise ValueError(f"{name}.alpha must lie in [0, 1]")
    path = np.asarray(sprite.path, dtype=np.float64)
    if path.shape == (2,):
        path = np.broadcast_to(path, (n_frames, 2))
    elif path.ndim == 2 and path.shape[1] == 2 and len(path) == 1:
        path = np.broadcast_to(path[0], (n_frames, 2))
    if path.shape != (n_frames, 2):
        raise ValueError(f"{name}.path must have shape ({n_frames}, 2) (a centre per frame) or (2,), got {path.shape}")
    if sprite.angle is None:
        angle = np.zeros(n_frames)
    else:
        angle = np.asarray(sprite.angle, dtype=np.float64)
        if angle.shape == ():
            angle = np.full(n_frames, float(angle))
        if angle.shape != (n_frames,):
            raise ValueError(f"{name}.angle must have shape ({n_frames},), got {angle.shape}")
    return texture, alpha, path, angle


# --------------------------------------------------------------------------- geometry


def camera_matrix(camera, size) -> np.ndarray:
    """The 2x3 similarity matrix of a camera row, mapping reference-view points to frame points.

    ``p_t = R(angle) (p - c) + c + (dx, dy)`` with ``c = ((W - 1) / 2, (H - 1) / 2)``
    and ``R`` the counter-clockwise (on screen) rotation of ``cv2.getRotationMatrix2D``.

    Parameters
    ----------
    camera : array_like (3,) or (T, 3)
        ``(dx, dy, angle_deg)`` rows, as in :attr:`Scene.camera`.
    size : (H, W)
        Frame size.

    Returns
    -------
    ndarray (2, 3) or (T, 2, 3) float64
        ``A`` such that ``A @ [x, y, 1]`` is the point's position in the frame. Warp a
        frame back to the reference view with ``cv2.warpAffine(frame, A, (W, H),
        flags=cv2.WARP_INVERSE_MAP)``.
    """
    camera = np.asarray(camera, dtype=np.float64)
    if camera.shape[-1:] != (3,) or camera.ndim not in (1, 2):
        raise ValueError(f"camera must have shape (3,) or (T, 3), got {camera.shape}")
    H, W = check_size(tuple(size), minimum=1)
    cx, cy = (W - 1) / 2.0, (H - 1) / 2.0
    rows = np.atleast_2d(camera)
    theta = np.deg2rad(rows[:, 2])
    a, b = np.cos(theta), np.sin(theta)
    A = np.empty((len(rows), 2, 3))
    A[:, 0, 0], A[:, 0, 1] = a, b
    A[:, 1, 0], A[:, 1, 1] = -b, a
    A[:, 0, 2] = (1 - a) * cx - b * cy + rows[:, 0]
    A[:, 1, 2] = b * cx + (1 - a) * cy + rows[:, 1]
    return A[0] if camera.ndim == 1 else A


def _apply(A: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 2x3 affine matrix to points (..., 2)."""
    return points @ A[:, :2].T + A[:, 2]


def _sprite_matrix(texture_shape, center, angle_deg) -> np.ndarray:
    """2x3 matrix mapping texture coordinates to frame coordinates (rotate about the texture centre)."""
    h, w = texture_shape[:2]
    theta = np.deg2rad(angle_deg)
    a, b = np.cos(theta), np.sin(theta)
    R = np.array([[a, b], [-b, a]])
    c_tex = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    t = np.asarray(center, dtype=np.float64) - R @ c_tex
    return np.hstack([R, t[:, None]])


def paste(canvas: np.ndarray, texture: np.ndarray, alpha: np.ndarray, center, angle_deg: float):
    """Composite a sprite over ``canvas`` (float32, in place).

    Returns ``(rows, cols, coverage)``: the slices of the region touched and the
    resampled alpha there, or ``None`` when the sprite does not reach the frame.
    """
    H, W = canvas.shape[:2]
    h, w = texture.shape[:2]
    M = _sprite_matrix(texture.shape, center, angle_deg)
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    footprint = _apply(M, corners)
    x0 = max(int(np.floor(footprint[:, 0].min())) - 1, 0)
    y0 = max(int(np.floor(footprint[:, 1].min())) - 1, 0)
    x1 = min(int(np.ceil(footprint[:, 0].max())) + 2, W)
    y1 = min(int(np.ceil(footprint[:, 1].max())) + 2, H)
    if x1 <= x0 or y1 <= y0:
        return None
    M_roi = M.copy()
    M_roi[:, 2] -= (x0, y0)
    dsize = (x1 - x0, y1 - y0)
    # Premultiplied alpha: the colour of partly covered edge pixels is not darkened by the black border.
    premultiplied = texture.astype(np.float32) * alpha[..., None]
    color = cv2.warpAffine(premultiplied, M_roi, dsize, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    coverage = cv2.warpAffine(alpha, M_roi, dsize, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    np.clip(coverage, 0.0, 1.0, out=coverage)
    rows, cols = slice(y0, y1), slice(x0, x1)
    region = canvas[rows, cols]
    region *= 1.0 - coverage[..., None]
    region += color
    return rows, cols, coverage


def boxes_from_masks(masks: np.ndarray, ids=None) -> list[dict]:
    """Per frame ``{id: (x, y, w, h)}``: the tight box of each id's pixels in ``masks`` (T, H, W).

    ``ids`` lists the ids to look for (default: every positive value present).
    """
    masks = np.asarray(masks)
    if ids is None:
        ids = [int(i) for i in np.unique(masks) if i > 0]
    boxes = [{} for _ in range(len(masks))]
    for object_id in ids:
        where = masks == object_id
        rows, cols = where.any(axis=2), where.any(axis=1)  # (T, H), (T, W)
        present = rows.any(axis=1)
        top, left = rows.argmax(axis=1), cols.argmax(axis=1)
        bottom = rows.shape[1] - 1 - rows[:, ::-1].argmax(axis=1)
        right = cols.shape[1] - 1 - cols[:, ::-1].argmax(axis=1)
        for t in np.nonzero(present)[0]:
            boxes[t][int(object_id)] = (int(left[t]), int(top[t]), int(right[t] - left[t] + 1),
                                        int(bottom[t] - top[t] + 1))
    return [dict(sorted(frame.items())) for frame in boxes]


# --------------------------------------------------------------------------- the engine


def camera_shake(rng, n_frames: int, shake_px: float, shake_deg: float) -> np.ndarray:
    camera = np.zeros((n_frames, 3))
    camera[:, :2] = rng.uniform(-shake_px, shake_px, size=(n_frames, 2))
    camera[:, 2] = rng.uniform(-shake_deg, shake_deg, size=n_frames)
    return camera


def render(background, sprites, n_frames, *, noise=0.0, flicker=0.0, shake=0.0, occluders=(), seed=0,
           name="scene", fps=25.0, params=None, camera=None) -> Scene:
    """Render sprites over a static background into a clip with exact ground truth.

    Each frame is made in four steps, in this order:

    1. the reference view: the background, then the sprites far to near (``depth``
       descending), then the occluders (static, in front of everything; they hide
       objects but are not objects themselves);
    2. the camera: the reference view is warped by the frame's similarity transform
       ``A_t`` (bilinear, reflected borders), ``p_t = A_t p``;
    3. flicker: the whole frame is multiplied by ``g_t = 1 + flicker * u_t``,
       ``u_t ~ U(-1, 1)`` (a global illumination change);
    4. sensor noise: ``+ N(0, noise^2)`` per pixel and channel, then rounding and
       clipping to uint8.

    Parameters
    ----------
    background : ndarray (H, W, 3) uint8
        The static scene, BGR.
    sprites : sequence of Sprite
        The objects; object id ``i + 1`` is ``sprites[i]``.
    n_frames : int
    noise : float
        Standard deviation of the Gaussian sensor noise, in gray levels.
    flicker : float in [0, 1)
        Relative amplitude of the per-frame global brightness change.
    shake : float
        Camera-shake amplitude: translation uniform in ``[-shake, shake]`` px and
        rotation uniform in ``[-shake / 4, shake / 4]`` degrees, independently per frame.
    occluders : sequence of Sprite
        Static things in front of the objects (a billboard, a pillar).
    seed : int
        Seeds the shake, flicker and noise streams.
    name : str
    fps : float
    params : dict, optional
        Stored as :attr:`Scene.params` (the builders pass their arguments).
    camera : ndarray (T, 3), optional
        An explicit camera motion instead of random ``shake`` (both cannot be given).

    Returns
    -------
    Scene
    """
    background = as_image(background, "background", ndim=(3,), dtypes=(np.uint8,))
    if background.shape[2] != 3:
        raise ValueError(f"background must have shape (H, W, 3) (BGR), got {background.shape}")
    H, W = background.shape[:2]
    n_frames = check_positive_int(n_frames, "n_frames")
    noise, flicker, shake = check_nuisances(noise, flicker, shake)
    seed = check_seed(seed)
    fps = check_number(fps, "fps", low=0.0, low_inclusive=False)
    if isinstance(sprites, Sprite) or isinstance(occluders, Sprite):
        raise TypeError("sprites and occluders must be sequences of Sprite (wrap a single one in a list)")
    sprites, occluders = list(sprites), list(occluders)
    objects = [_check_sprite(s, f"sprites[{i}]", n_frames) for i, s in enumerate(sprites)]
    occluder_data = [_check_sprite(s, f"occluders[{i}]", n_frames) for i, s in enumerate(occluders)]
    camera = _camera_motion(camera, shake, n_frames, seed)
    gains = flicker_gains(flicker, n_frames, seed)
    noise_rng = np.random.default_rng([seed, NOISE])

    order = sorted(range(len(objects)), key=lambda i: -float(sprites[i].depth))  # stable: far to near
    matrices = camera_matrix(camera, (H, W))
    base = background.astype(np.float32)
    frames = np.empty((n_frames, H, W, 3), np.uint8)
    masks = np.zeros((n_frames, H, W), np.int16)
    occluded = np.zeros((n_frames, len(objects)), bool)
    for t in range(n_frames):
        canvas = _reference_view(base, objects, order, occluder_data, t, masks, occluded)
        if np.any(camera[t] != 0):
            canvas = cv2.warpAffine(canvas, matrices[t], (W, H), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_REFLECT_101)
            masks[t] = cv2.warpAffine(masks[t], matrices[t], (W, H), flags=cv2.INTER_NEAREST,
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        frames[t] = expose(canvas, gains[t], noise, noise_rng)
    centers, moving = _true_centers(objects, matrices, (H, W))
    return Scene(
        name=str(name), frames=frames, masks=masks, boxes=boxes_from_masks(masks, range(1, len(objects) + 1)),
        centers=centers, labels={i + 1: str(s.label) for i, s in enumerate(sprites)}, camera=camera,
        occluded=occluded, regions={}, fps=fps, params=dict(params or {}),
        extra=Extras(gain=gains, moving=moving, background=background.copy()),
    )


def _camera_motion(camera, shake: float, n_frames: int, seed: int) -> np.ndarray:
    """(T, 3): the explicit ``camera``, or random shake of amplitude ``shake``, or zeros."""
    if camera is not None:
        if shake:
            raise ValueError("give either shake or camera, not both")
        camera = np.array(camera, dtype=np.float64)
        if camera.shape != (n_frames, 3) or not np.all(np.isfinite(camera)):
            raise ValueError(f"camera must be a finite array of shape ({n_frames}, 3), got {camera.shape}")
        return camera
    if shake > 0:
        return camera_shake(np.random.default_rng([seed, SHAKE]), n_frames, shake, shake * SHAKE_DEGREES_PER_PIXEL)
    return np.zeros((n_frames, 3))


def flicker_gains(flicker: float, n_frames: int, seed: int) -> np.ndarray:
    """(T,) the global brightness factor of each frame, ``1 + flicker * U(-1, 1)``."""
    if flicker > 0:
        return 1.0 + flicker * np.random.default_rng([seed, FLICKER]).uniform(-1.0, 1.0, size=n_frames)
    return np.ones(n_frames)


def expose(canvas: np.ndarray, gain: float, noise: float, noise_rng) -> np.ndarray:
    """Flicker, then sensor noise, then rounding to uint8 (``canvas`` float32 is modified)."""
    if gain != 1.0:
        canvas *= gain
    if noise > 0:
        canvas += noise_rng.normal(0.0, noise, size=canvas.shape).astype(np.float32)
    return np.clip(np.rint(canvas), 0, 255).astype(np.uint8)


def _reference_view(base, objects, order, occluder_data, t, masks, occluded) -> np.ndarray:
    """Frame ``t`` before the camera: the objects far to near, then the occluders.

    Writes the frame's object ids into ``masks[t]`` and whether each object is mostly hidden
    into ``occluded[t]``.
    """
    H, W = base.shape[:2]
    canvas = base.copy()
    mask = np.zeros((H, W), np.int16)
    footprints = {}
    for i in order:
        texture, alpha, path, angle = objects[i]
        if not np.all(np.isfinite(path[t])):
            continue
        pasted = paste(canvas, texture, alpha, path[t], angle[t])
        if pasted is not None:
            rows, cols, coverage = pasted
            inside = coverage >= 0.5
            mask[rows, cols][inside] = i + 1
            footprints[i] = (rows, cols, inside)
    if occluder_data:
        hidden = np.zeros((H, W), bool)
        for texture, alpha, path, angle in occluder_data:
            if not np.all(np.isfinite(path[t])):
                continue
            pasted = paste(canvas, texture, alpha, path[t], angle[t])
            if pasted is not None:
                rows, cols, coverage = pasted
                hidden[rows, cols] |= coverage >= 0.5
        mask[hidden] = 0
        for i, (rows, cols, inside) in footprints.items():
            total = np.count_nonzero(inside)
            if total:
                occluded[t, i] = np.count_nonzero(hidden[rows, cols] & inside) > OCCLUDED_FRACTION * total
    masks[t] = mask
    return canvas


def _true_centers(objects, matrices, size) -> tuple[np.ndarray, np.ndarray]:
    """(T, N, 2) the centres through the camera (NaN outside the frame) and (T, N) whether each moved."""
    H, W = size
    n_frames = len(matrices)
    centers = np.full((n_frames, len(objects), 2), np.nan)
    moving = np.zeros((n_frames, len(objects)), bool)
    for i, (_, _, path, angle) in enumerate(objects):
        points = np.einsum("tij,tj->ti", matrices[:, :, :2], path) + matrices[:, :, 2]
        inside = (points[:, 0] >= -0.5) & (points[:, 0] < W - 0.5) & (points[:, 1] >= -0.5) & (points[:, 1] < H - 0.5)
        centers[inside, i] = points[inside]
        step = np.abs(np.diff(path, axis=0)).sum(axis=1) + np.abs(np.diff(angle))
        moving[1:, i] = step > 1e-9
    return centers, moving
