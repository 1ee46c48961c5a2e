"""Textures from the photographs that scikit-image ships: backgrounds, and the sprites of cars and people."""

from __future__ import annotations

import functools

import cv2
import numpy as np

from ..video import to_gray

__all__ = ["load_photo", "PHOTOS"]

#: The photographs a scene can be made of (names in ``skimage.data``).
PHOTOS = ("grass", "gravel", "brick", "camera", "astronaut", "coffee", "chelsea", "rocket")


@functools.lru_cache(maxsize=None)
def _photo_cached(name: str) -> np.ndarray:
    import skimage.data

    image = getattr(skimage.data, name)()
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    else:
        image = image[..., 2::-1]  # RGB -> BGR
    image = np.ascontiguousarray(image, dtype=np.uint8)
    image.setflags(write=False)
    return image


def load_photo(name: str) -> np.ndarray:
    """A scikit-image photograph as BGR uint8 (H, W, 3) (gray ones are replicated). Offline, cached.

    ``name`` is one of "grass", "gravel", "brick", "camera", "astronaut", "coffee",
    "chelsea", "rocket".
    """
    return _photo_cached(check_photo(name, "name")).copy()


def check_photo(name, argument: str) -> str:
    if not isinstance(name, str):
        raise TypeError(f"{argument} must be a photo name (str), got {type(name).__name__}")
    if name not in PHOTOS:
        raise ValueError(f"{argument} must be one of {', '.join(PHOTOS)}; got {name!r}")
    return name


def fit(image: np.ndarray, size) -> np.ndarray:
    """Centre-crop ``image`` to the aspect ratio of ``size`` = (h, w), then resize to it."""
    h, w = size
    H, W = image.shape[:2]
    if W * h > H * w:  # too wide
        crop_w = max(1, round(H * w / h))
        x0 = (W - crop_w) // 2
        image = image[:, x0:x0 + crop_w]
    else:
        crop_h = max(1, round(W * h / w))
        y0 = (H - crop_h) // 2
        image = image[y0:y0 + crop_h]
    interpolation = cv2.INTER_AREA if image.shape[0] > h else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(image), (w, h), interpolation=interpolation)


def crop(rng, image: np.ndarray, size) -> np.ndarray:
    """A random crop of ``image`` with the aspect of ``size``, resized to ``size``."""
    h, w = size
    H, W = image.shape[:2]
    scale = rng.uniform(0.25, 0.5) * min(H / h, W / w)
    ch, cw = max(2, int(h * scale)), max(2, int(w * scale))
    y0 = int(rng.integers(0, H - ch + 1))
    x0 = int(rng.integers(0, W - cw + 1))
    return fit(image[y0:y0 + ch, x0:x0 + cw], (h, w))


def tinted(gray_bgr: np.ndarray, tint, gain=1.0, offset=0.0) -> np.ndarray:
    """Colour a gray photo: each BGR channel scaled by ``tint``."""
    gray = gray_bgr[..., :1].astype(np.float32)
    out = gray * (np.asarray(tint, np.float32) * gain) + offset
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def modulated(rng, color, size, photo="chelsea", depth=0.35) -> np.ndarray:
    """A uniform BGR colour modulated by the luminance of a random photo crop: a textured surface."""
    patch = to_gray(crop(rng, load_photo(photo), size)).astype(np.float32) / 255.0
    shade = (1.0 - depth) + depth * patch
    return np.clip(np.rint(shade[..., None] * np.asarray(color, np.float32)), 0, 255).astype(np.uint8)


# Saturated BGR body colours that stand out from gray asphalt and green grass.
CAR_COLORS = [(40, 40, 200), (200, 90, 30), (30, 170, 230), (240, 240, 240), (40, 40, 40), (150, 60, 150),
               (60, 160, 60), (20, 110, 230)]


def car_sprite(rng, length: int, width: int, color, facing_right: bool = True):
    """A car seen from above, driving along x: a textured body with dark windscreens."""
    texture = modulated(rng, color, (width, length), photo="coffee", depth=0.3)
    glass = np.array([70, 50, 40], np.float32)
    front = slice(int(0.62 * length), int(0.76 * length))
    rear = slice(int(0.16 * length), int(0.26 * length))
    if not facing_right:
        front, rear = slice(length - front.stop, length - front.start), slice(length - rear.stop, length - rear.start)
    inner = slice(max(1, width // 8), width - max(1, width // 8))
    texture[inner, front] = glass
    texture[inner, rear] = (0.8 * glass).astype(np.uint8)
    alpha = np.ones((width, length), bool)
    r = max(1, min(width, length) // 6)  # rounded corners
    yy, xx = np.mgrid[0:width, 0:length]
    for cy, cx in [(r, r), (r, length - 1 - r), (width - 1 - r, r), (width - 1 - r, length - 1 - r)]:
        corner = ((yy < r) if cy == r else (yy > width - 1 - r)) & ((xx < r) if cx == r else (xx > length - 1 - r))
        alpha[corner & ((yy - cy) ** 2 + (xx - cx) ** 2 > r * r)] = False
    return texture, alpha


def pedestrian_sprite(rng, height: int, width: int):
    """An upright person seen obliquely: head, shirt and trousers, textured."""
    shirt = CAR_COLORS[int(rng.integers(len(CAR_COLORS)))]
    texture = modulated(rng, shirt, (height, width), photo="astronaut", depth=0.4)
    legs = slice(int(0.6 * height), height)
    texture[legs] = modulated(rng, (90, 60, 40), (height - legs.start, width), photo="chelsea", depth=0.4)
    head = int(0.22 * height)
    texture[:head] = (120, 160, 210)
    yy, xx = np.mgrid[0:height, 0:width]
    cx = (width - 1) / 2
    alpha = np.zeros((height, width), bool)
    alpha |= (xx - cx) ** 2 / (0.3 * width) ** 2 + (yy - head / 2) ** 2 / (head / 2) ** 2 <= 1.0  # head
    body = (yy >= head) & (yy < legs.start) & (np.abs(xx - cx) <= 0.5 * width)
    leg_gap = (yy >= legs.start + 2) & (np.abs(xx - cx) < max(0.5, 0.08 * width))
    alpha |= body | ((yy >= legs.start) & (np.abs(xx - cx) <= 0.4 * width) & ~leg_gap)
    return texture, alpha


def ellipse_alpha(h: int, w: int) -> np.ndarray:
    """Anti-aliased ellipse coverage filling an (h, w) box (4x supersampled)."""
    s = 4
    yy, xx = np.mgrid[0:h * s, 0:w * s]
    yy = (yy + 0.5) / s - h / 2
    xx = (xx + 0.5) / s - w / 2
    inside = (xx / (w / 2)) ** 2 + (yy / (h / 2)) ** 2 <= 1.0
    return inside.reshape(h, s, w, s).mean(axis=(1, 3)).astype(np.float32)
