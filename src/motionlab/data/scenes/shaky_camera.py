"""A handheld camera over a static photograph: a smooth intended pan plus random shake."""

from __future__ import annotations

import cv2
import numpy as np

from ..._validate import check_number
from .builder import builder, common
from .render import NOISE, SHAKE, camera_matrix, camera_shake, expose, flicker_gains
from .textures import check_photo, load_photo
from .types import Scene, ShakyCameraExtras

__all__ = ["shaky_camera"]


@builder
def shaky_camera(n_frames=60, size=(240, 320), *, shake_px=4.0, shake_deg=1.0, pan_px_per_frame=0.5,
                 image="coffee", noise=0.0, flicker=0.0, seed=0, fps=25.0) -> Scene:
    """A handheld camera over a static photograph: a smooth intended pan plus random shake.

    The photograph is larger than the frame; the reference view is its central
    (H, W) window. Frame ``t`` shows the photograph through the similarity transform
    ``camera[t] = (dx, dy, angle)`` (see :func:`camera_matrix`: a scene point at ``p``
    in the reference view appears at ``A_t p`` in frame ``t``), with

    - the intended motion: ``dx = -pan_px_per_frame * t`` (the camera pans right, so
      the content moves left), ``dy = 0``, ``angle = 0``; recorded in
      ``extra["intended"]`` (T, 3);
    - plus the shake: ``dx, dy`` uniform in ``[-shake_px, shake_px]`` and the angle
      uniform in ``[-shake_deg, shake_deg]``, independently per frame; recorded in
      ``extra["shake"]`` (T, 3) = ``camera - intended``.

    The frames are sampled from the photograph (Gaussian-presmoothed, sigma 0.7,
    against aliasing) with bicubic interpolation, so warping frame ``t`` by ``A_t``
    inverse gives the reference view (``extra["reference"]``, also
    ``extra["background"]``) up to interpolation. There are no objects. The extras are
    :class:`ShakyCameraExtras`.
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, 0.0, seed)
    shake_px = check_number(shake_px, "shake_px", low=0.0)
    shake_deg = check_number(shake_deg, "shake_deg", low=0.0, high=45.0)
    pan = check_number(pan_px_per_frame, "pan_px_per_frame")
    source = load_photo(check_photo(image, "image"))
    intended = np.zeros((T, 3))
    intended[:, 0] = -pan * np.arange(T)
    shake = camera_shake(np.random.default_rng([nuisance["seed"], SHAKE]), T, shake_px, shake_deg)
    camera = intended + shake
    big = _photo_around(source, camera, (H, W), shake_deg)
    offset = np.array([(big.shape[1] - W) / 2.0, (big.shape[0] - H) / 2.0])  # reference view -> photo
    A = camera_matrix(camera, (H, W))
    gains = flicker_gains(nuisance["flicker"], T, nuisance["seed"])
    noise_rng = np.random.default_rng([nuisance["seed"], NOISE])
    frames = np.empty((T, H, W, 3), np.uint8)
    for t in range(T):
        # frame(p') = photo(offset + A_t^{-1} p'): compose "frame -> reference -> photo" and warp inversely.
        to_photo = cv2.invertAffineTransform(A[t])
        to_photo[:, 2] += offset
        frame = cv2.warpAffine(big, to_photo, (W, H), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REFLECT_101)
        frames[t] = expose(frame, gains[t], nuisance["noise"], noise_rng)
    to_reference = np.array([[1.0, 0.0, offset[0]], [0.0, 1.0, offset[1]]])
    reference = cv2.warpAffine(big, to_reference, (W, H), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
    reference = np.clip(np.rint(reference), 0, 255).astype(np.uint8)
    return Scene(
        name="shaky_camera", frames=frames, masks=np.zeros((T, H, W), np.int16), boxes=[{} for _ in range(T)],
        centers=np.zeros((T, 0, 2)), labels={}, camera=camera, occluded=np.zeros((T, 0), bool), regions={},
        fps=check_number(fps, "fps", low=0.0, low_inclusive=False), params={},
        extra=ShakyCameraExtras(gain=gains, moving=np.zeros((T, 0), bool), background=reference.copy(),
                                intended=intended, shake=shake, reference=reference),
    )


def _photo_around(source: np.ndarray, camera: np.ndarray, size, shake_deg: float) -> np.ndarray:
    """The photograph scaled so that every frame's view stays inside it, presmoothed, float32."""
    H, W = size
    half_diag = 0.5 * np.hypot(H, W)
    reach = np.abs(camera[:, :2]).max(axis=0) + half_diag * np.deg2rad(shake_deg) + 4
    need_h, need_w = H + 2 * reach[1], W + 2 * reach[0]
    scale = max(need_h / source.shape[0], need_w / source.shape[1], min(H / source.shape[0], W / source.shape[1]) * 1.6)
    big = cv2.resize(source, (int(np.ceil(source.shape[1] * scale)), int(np.ceil(source.shape[0] * scale))),
                     interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)
    return cv2.GaussianBlur(big.astype(np.float32), (0, 0), 0.7)
