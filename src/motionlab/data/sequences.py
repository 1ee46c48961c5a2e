"""Two-frame sequences with exact dense optical-flow ground truth.

Each builder returns a :class:`FlowPair`: two gray frames and the flow of the
pixels of the first one,

    frame2(x + u(x, y), y + v(x, y)) = frame1(x, y),

with ``u`` along x (columns) and ``v`` along y (rows), in pixels; integer
coordinates are pixel centres.

How the ground truth is made exact
----------------------------------
A photograph (scikit-image, gray, Gaussian-presmoothed so that it is smooth at the
pixel scale) on a canvas somewhat larger than the frames is the *continuous model*
``I``: its cubic B-spline interpolant (``scipy.ndimage.map_coordinates``,
``order=3``). ``frame1`` samples ``I`` on the pixel grid (which returns the canvas
pixels exactly), and ``frame2(q) = I(G(q))`` samples the same model through the
inverse ``G`` of the motion ``F(p) = p + flow(p)``. So ``frame2(F(p)) = I(p) =
frame1(p)`` holds exactly for the model; the only error is that of interpolating
between the photo's pixels, which the presmoothing makes small. Because the canvas
extends beyond the frame, content that enters ``frame2`` across its border is real
photograph, not a reflection. The sinusoid is exact analytically.

``valid`` marks the pixels of ``frame1`` whose correspondence is in view in
``frame2``: inside the frame and not occluded.

References
----------
.. [1] J. L. Barron, D. J. Fleet, S. S. Beauchemin, "Performance of optical flow
   techniques", IJCV 12(1), 43-77, 1994 (the "Sinusoid 1" sequence).
.. [2] D. Scharstein, H. Hirschmüller, Y. Kitajima, G. Krathwohl, N. Nesic, X. Wang,
   P. Westling, "High-resolution stereo datasets with subpixel-accurate ground
   truth", GCPR 2014 (the Motorcycle pair that ``skimage.data.stereo_motorcycle``
   ships).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from .._validate import check_number, check_positive_int, check_seed, check_size
from .scenes.textures import check_photo, fit, load_photo
from .video import LUMA_BGR

__all__ = [
    "FlowPair",
    "photo",
    "translation",
    "zoom",
    "rotation",
    "sinusoid",
    "moving_square",
    "stereo_motorcycle",
    "warp_back",
    "SEQUENCES",
]

MIN_SIZE = 16


@dataclass
class FlowPair:
    """Two frames and the exact flow between them.

    Attributes
    ----------
    name : str
    frame1, frame2 : ndarray (H, W)
        Gray frames, float64 in [0, 255] (uint8 when made with ``quantize=True``).
    flow : ndarray (H, W, 2) float64
        ``flow[..., 0] = u`` (along x, columns), ``flow[..., 1] = v`` (along y, rows):
        the displacement of each pixel of ``frame1``; NaN where unknown.
    valid : ndarray (H, W) bool
        Pixels of ``frame1`` whose correspondence ``(x + u, y + v)`` is in view in
        ``frame2``: inside the frame and not occluded.
    params : dict
        The arguments it was made with.
    """

    name: str
    frame1: np.ndarray
    frame2: np.ndarray
    flow: np.ndarray
    valid: np.ndarray
    params: dict = field(default_factory=dict)

    @property
    def u(self) -> np.ndarray:
        return self.flow[..., 0]

    @property
    def v(self) -> np.ndarray:
        return self.flow[..., 1]

    @property
    def shape(self) -> tuple[int, int]:
        return self.frame1.shape

    def __repr__(self) -> str:
        H, W = self.frame1.shape
        return f"FlowPair({self.name!r}, {H}x{W}, {self.frame1.dtype}, {self.valid.mean():.0%} valid)"


# --------------------------------------------------------------------------- helpers




def _check_pair(value, name: str) -> tuple[float, float]:
    if not isinstance(value, (tuple, list, np.ndarray)) or len(value) != 2:
        raise TypeError(f"{name} must be a pair of numbers, got {value!r}")
    return check_number(value[0], f"{name}[0]"), check_number(value[1], f"{name}[1]")




def _gray(image: np.ndarray) -> np.ndarray:
    """BGR uint8 -> gray float64 (BT.601 luma, not rounded)."""
    return image.astype(np.float64) @ LUMA_BGR


def _canvas(image: str, size, margin: int, sigma: float) -> np.ndarray:
    """The continuous model's samples: a gray photo crop of (H + 2 margin, W + 2 margin), presmoothed."""
    H, W = size
    canvas = _gray(fit(load_photo(image), (H + 2 * margin, W + 2 * margin)))
    if sigma > 0:
        canvas = ndimage.gaussian_filter(canvas, sigma, mode="mirror")
    return canvas


def photo(name="camera", size=(128, 128), *, sigma=1.0) -> np.ndarray:
    """A smooth gray crop of a scikit-image photograph, (H, W) float64 in [0, 255].

    The photo is centre-cropped to the aspect of ``size``, resized (area averaging),
    converted to gray (BT.601 luma) and smoothed with a Gaussian of ``sigma`` pixels
    (``sigma=0``: no smoothing).
    """
    size = check_size(size, minimum=MIN_SIZE)
    sigma = check_number(sigma, "sigma", low=0.0)
    return np.clip(_canvas(name, size, 0, sigma), 0.0, 255.0)


def _sample(canvas: np.ndarray, margin: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The model I at frame coordinates (x, y): cubic spline of the canvas."""
    return ndimage.map_coordinates(canvas, [y + margin, x + margin], order=3, mode="mirror")


def _in_view(x: np.ndarray, y: np.ndarray, size) -> np.ndarray:
    H, W = size
    return (x >= 0) & (x <= W - 1) & (y >= 0) & (y <= H - 1)


def _finish(name, frame1, frame2, flow, valid, params, *, noise, brightness, quantize, seed) -> FlowPair:
    """Lighting change, sensor noise, quantization; then the FlowPair."""
    frame2 = frame2 * brightness
    if noise > 0:
        rng = np.random.default_rng(seed)
        frame1 = frame1 + rng.normal(0.0, noise, size=frame1.shape)
        frame2 = frame2 + rng.normal(0.0, noise, size=frame2.shape)
    frame1, frame2 = np.clip(frame1, 0.0, 255.0), np.clip(frame2, 0.0, 255.0)
    if quantize:
        frame1, frame2 = np.rint(frame1).astype(np.uint8), np.rint(frame2).astype(np.uint8)
    return FlowPair(name, frame1, frame2, flow, valid, params)


def _warp_pair(name, size, forward, inverse, params, *, image, sigma, noise, brightness, quantize, seed):
    """Frames of a photo moved by ``forward`` (p -> F(p)), with ``inverse`` = F^-1, both on (x, y) arrays."""
    H, W = size
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    fx, fy = forward(x, y)
    gx, gy = inverse(x, y)
    reach = max(np.abs(gx - x).max(), np.abs(gy - y).max())
    margin = int(np.ceil(reach)) + 8  # the spline's support and the smoothing stay inside the canvas
    canvas = _canvas(image, size, margin, sigma)
    frame1 = canvas[margin:margin + H, margin:margin + W].copy()
    frame2 = _sample(canvas, margin, gx, gy)
    flow = np.stack([fx - x, fy - y], axis=-1)
    valid = _in_view(fx, fy, size)
    return _finish(name, frame1, frame2, flow, valid, params, noise=noise, brightness=brightness,
                   quantize=quantize, seed=seed)


def _common(size, image, noise, brightness, quantize, seed, sigma):
    size = check_size(size, minimum=MIN_SIZE)
    check_photo(image, "image")
    noise = check_number(noise, "noise", low=0.0)
    brightness = check_number(brightness, "brightness", low=0.0, low_inclusive=False)
    if not isinstance(quantize, (bool, np.bool_)):
        raise TypeError(f"quantize must be a bool, got {type(quantize).__name__}")
    sigma = check_number(sigma, "sigma", low=0.0)
    return size, dict(image=image, sigma=sigma, noise=noise, brightness=brightness, quantize=bool(quantize),
                      seed=check_seed(seed))


def _center(center, size):
    H, W = size
    if center is None:
        return (W - 1) / 2.0, (H - 1) / 2.0
    return _check_pair(center, "center")


# --------------------------------------------------------------------------- builders


def translation(size=(128, 128), shift=(0.5, 0.25), *, image="camera", noise=0.0, brightness=1.0, quantize=False,
                seed=0, sigma=1.0) -> FlowPair:
    """A photograph translated by ``shift = (u, v)`` pixels: constant flow.

    ``brightness != 1`` multiplies ``frame2`` (a lighting change that breaks brightness
    constancy); ``noise`` adds Gaussian noise of that standard deviation (gray levels)
    to both frames; ``quantize`` rounds both to uint8.
    """
    params = dict(size=size, shift=shift, image=image, noise=noise, brightness=brightness, quantize=quantize,
                  seed=seed, sigma=sigma)
    size, options = _common(size, image, noise, brightness, quantize, seed, sigma)
    u, v = _check_pair(shift, "shift")
    return _warp_pair("translation", size, lambda x, y: (x + u, y + v), lambda x, y: (x - u, y - v), params,
                      **options)


def zoom(size=(128, 128), scale=1.03, center=None, *, image="camera", noise=0.0, brightness=1.0, quantize=False,
         seed=0, sigma=1.0) -> FlowPair:
    """A photograph scaled by ``scale`` about ``center`` (x, y): the flow of a camera moving forward.

    ``F(p) = c + scale (p - c)``, so the flow ``(scale - 1)(p - c)`` diverges from the
    focus of expansion ``c`` (default: the frame centre) for ``scale > 1``.
    """
    params = dict(size=size, scale=scale, center=center, image=image, noise=noise, brightness=brightness,
                  quantize=quantize, seed=seed, sigma=sigma)
    size, options = _common(size, image, noise, brightness, quantize, seed, sigma)
    s = check_number(scale, "scale", low=0.5, high=2.0)
    cx, cy = _center(center, size)
    return _warp_pair("zoom", size, lambda x, y: (cx + s * (x - cx), cy + s * (y - cy)),
                      lambda x, y: (cx + (x - cx) / s, cy + (y - cy) / s), params, **options)


def rotation(size=(128, 128), degrees=2.0, center=None, *, image="camera", noise=0.0, brightness=1.0,
             quantize=False, seed=0, sigma=1.0) -> FlowPair:
    """A photograph rotated by ``degrees`` about ``center`` (default: the frame centre).

    Positive angles turn counter-clockwise on the screen (the ``cv2.getRotationMatrix2D``
    convention, y pointing down): ``F(p) = R (p - c) + c`` with
    ``R = [[cos a, sin a], [-sin a, cos a]]``.
    """
    params = dict(size=size, degrees=degrees, center=center, image=image, noise=noise, brightness=brightness,
                  quantize=quantize, seed=seed, sigma=sigma)
    size, options = _common(size, image, noise, brightness, quantize, seed, sigma)
    a = np.deg2rad(check_number(degrees, "degrees", low=-45.0, high=45.0))
    cx, cy = _center(center, size)
    cos, sin = np.cos(a), np.sin(a)

    def forward(x, y):
        return cx + cos * (x - cx) + sin * (y - cy), cy - sin * (x - cx) + cos * (y - cy)

    def inverse(x, y):
        return cx + cos * (x - cx) - sin * (y - cy), cy + sin * (x - cx) + cos * (y - cy)

    return _warp_pair("rotation", size, forward, inverse, params, **options)


def sinusoid(size=(128, 128), velocity=(1.585, 0.863), wavelength=6.0, angles=(54.0, -27.0), *, noise=0.0,
             quantize=False, seed=0) -> FlowPair:
    r"""Barron et al.'s "Sinusoid 1": two plane waves translating with one velocity [1]_.

    .. math::

        I(\mathbf{x}, t) = 127.5 + 63.75 \sum_{i=1}^{2} \sin\big(\mathbf{k}_i \cdot
        (\mathbf{x} - \mathbf{v} t)\big), \qquad
        \mathbf{k}_i = \frac{2\pi}{\lambda} (\cos\theta_i, \sin\theta_i)

    with ``frame1 = I(., 0)``, ``frame2 = I(., 1)`` and the flow ``v`` everywhere.
    The defaults are Sinusoid 1's: wavelength 6 px, wave normals at 54 and -27
    degrees (measured from +x towards +y, i.e. rows), velocity (1.585, 0.863), whose
    normal components are the 1.63 and 1.02 px/frame of the paper. Because it is a
    sum of two gratings, each window sees both orientations: the aperture problem is
    solved everywhere, but the pattern is periodic (aliasing beyond half a wavelength).
    """
    params = dict(size=size, velocity=velocity, wavelength=wavelength, angles=angles, noise=noise,
                  quantize=quantize, seed=seed)
    H, W = check_size(size, minimum=MIN_SIZE)
    vx, vy = _check_pair(velocity, "velocity")
    wavelength = check_number(wavelength, "wavelength", low=2.0)
    a1, a2 = _check_pair(angles, "angles")
    if not isinstance(quantize, (bool, np.bool_)):
        raise TypeError(f"quantize must be a bool, got {type(quantize).__name__}")
    noise = check_number(noise, "noise", low=0.0)
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    k = 2 * np.pi / wavelength

    def pattern(t):
        return 127.5 + 63.75 * sum(np.sin(k * (np.cos(a) * (x - vx * t) + np.sin(a) * (y - vy * t)))
                                   for a in np.deg2rad([a1, a2]))

    flow = np.empty((H, W, 2))
    flow[..., 0], flow[..., 1] = vx, vy
    valid = _in_view(x + vx, y + vy, (H, W))
    return _finish("sinusoid", pattern(0.0), pattern(1.0), flow, valid, params, noise=noise, brightness=1.0,
                   quantize=quantize, seed=check_seed(seed))


def moving_square(size=(128, 128), shift=(2.0, 1.0), *, square=None, image="camera", texture="astronaut",
                  noise=0.0, brightness=1.0, quantize=False, seed=0, sigma=1.0) -> FlowPair:
    """A textured square moving by ``shift`` over a static, differently textured background.

    The square (side ``square``, default ``0.4 min(H, W)``, centred in ``frame1``) is
    cut from ``texture``; the background is ``image``. The flow is ``shift`` on the
    square's pixels and 0 elsewhere: a motion discontinuity at its border.
    ``valid`` is False on the background pixels that the square covers in ``frame2``
    (occluded) and on pixels that leave the frame. The pixels the square uncovers in
    ``frame2`` (disoccluded) have no correspondence in ``frame1`` at all.

    The square's edge is hard: pixel ``p`` belongs to it in ``frame1`` when its centre
    lies inside it, and to it in ``frame2`` when ``p - shift`` does.
    """
    params = dict(size=size, shift=shift, square=square, image=image, texture=texture, noise=noise,
                  brightness=brightness, quantize=quantize, seed=seed, sigma=sigma)
    size, options = _common(size, image, noise, brightness, quantize, seed, sigma)
    H, W = size
    u, v = _check_pair(shift, "shift")
    side = round(0.4 * min(H, W)) if square is None else check_positive_int(square, "square", minimum=4)
    if side > min(H, W) - 2:
        raise ValueError(f"square must be smaller than the frame (< {min(H, W) - 2}), got {side}")
    check_photo(texture, "texture")
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    x0, y0 = (W - side) / 2.0, (H - side) / 2.0  # the square covers [x0, x0 + side) x [y0, y0 + side)

    def inside(px, py):
        return (px >= x0 - 0.5) & (px < x0 + side - 0.5) & (py >= y0 - 0.5) & (py < y0 + side - 0.5)

    margin = int(np.ceil(max(abs(u), abs(v)))) + 8
    background = _canvas(image, size, 0, options["sigma"])
    patch_canvas = _canvas(texture, size, margin, options["sigma"])
    in1 = inside(x, y)
    in2 = inside(x - u, y - v)
    frame1 = np.where(in1, patch_canvas[margin:margin + H, margin:margin + W], background)
    frame2 = np.where(in2, _sample(patch_canvas, margin, x - u, y - v), background)
    flow = np.zeros((H, W, 2))
    flow[in1] = (u, v)
    valid = _in_view(x + flow[..., 0], y + flow[..., 1], size)
    valid &= in1 | ~in2  # background pixels under the square in frame2 are occluded
    options.pop("image"), options.pop("sigma")
    return _finish("moving_square", frame1, frame2, flow, valid, params, **options)


def stereo_motorcycle(scale=0.5) -> FlowPair:
    """The Middlebury 2014 "Motorcycle" stereo pair as a flow pair with measured ground truth [2]_.

    ``frame1`` is the left view, ``frame2`` the right view (gray, float64), and the
    flow is horizontal: ``u = -disparity``, ``v = 0`` (a scene point at ``x`` in the
    left view is at ``x - d`` in the right view). Where the disparity is unknown
    (infinite in ``skimage.data.stereo_motorcycle``) the flow is NaN and ``valid`` is
    False; ``valid`` also excludes pixels whose match falls outside the right view.
    Unlike the other pairs this is real data: it has occlusions, specular surfaces
    and lighting differences between the cameras.

    Parameters
    ----------
    scale : float in (0, 1]
        Downscaling factor (area averaging); the disparity is scaled with it. A
        downscaled pixel is known only when all the full-resolution pixels it averages
        are known. For ``1 / scale`` an integer ``k`` the full-resolution images
        (500 x 741) are first cropped to multiples of ``k`` (500 x 740 for 0.5), so
        that each pixel averages exactly one ``k x k`` block.
    """
    scale = check_number(scale, "scale", low=0.0, high=1.0, low_inclusive=False)
    import skimage.data

    left, right, disparity = skimage.data.stereo_motorcycle()
    left = _gray(np.ascontiguousarray(left[..., ::-1]))
    right = _gray(np.ascontiguousarray(right[..., ::-1]))
    known = np.isfinite(disparity)
    disparity = np.where(known, disparity, 0.0).astype(np.float64)
    factor = 1.0 / scale
    if abs(factor - round(factor)) < 1e-9 and round(factor) > 1:
        # An integer factor k: crop to multiples of k so that each pixel averages exactly one k x k block.
        k = round(factor)
        H0, W0 = (left.shape[0] // k) * k, (left.shape[1] // k) * k
        left, right, disparity, known = left[:H0, :W0], right[:H0, :W0], disparity[:H0, :W0], known[:H0, :W0]
    H0, W0 = left.shape
    H, W = max(1, round(H0 * scale)), max(1, round(W0 * scale))
    if (H, W) != (H0, W0):
        left = cv2.resize(left, (W, H), interpolation=cv2.INTER_AREA)
        right = cv2.resize(right, (W, H), interpolation=cv2.INTER_AREA)
        disparity = cv2.resize(disparity, (W, H), interpolation=cv2.INTER_AREA) * (W / W0)
        known = cv2.resize(known.astype(np.float64), (W, H), interpolation=cv2.INTER_AREA) > 1 - 1e-9
    flow = np.zeros((H, W, 2))
    flow[..., 0] = np.where(known, -disparity, np.nan)
    flow[~known, 1] = np.nan
    x = np.arange(W)[None, :]
    with np.errstate(invalid="ignore"):
        valid = known & (x + flow[..., 0] >= 0)
    return FlowPair("stereo_motorcycle", np.clip(left, 0, 255), np.clip(right, 0, 255), flow, valid,
                    dict(scale=scale))


def warp_back(frame2: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """``frame2`` sampled at ``p + flow(p)`` (bicubic, ``cv2.remap``): should match ``frame1``.

    A quick check of a flow field (estimated or true): where the flow is right and
    brightness is constant, ``warp_back(frame2, flow) == frame1``. NaN flow gives NaN.
    """
    frame2 = np.asarray(frame2, dtype=np.float32)
    flow = np.asarray(flow, dtype=np.float64)
    if frame2.ndim != 2 or flow.shape != frame2.shape + (2,):
        raise ValueError(f"frame2 must be (H, W) and flow (H, W, 2), got {frame2.shape} and {flow.shape}")
    H, W = frame2.shape
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    unknown = ~np.all(np.isfinite(flow), axis=-1)
    map_x = np.where(unknown, 0, x + flow[..., 0]).astype(np.float32)
    map_y = np.where(unknown, 0, y + flow[..., 1]).astype(np.float32)
    out = cv2.remap(frame2, map_x, map_y, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    out[unknown] = np.nan
    return out


# name -> builder, for listings.
SEQUENCES = {
    "translation": translation,
    "zoom": zoom,
    "rotation": rotation,
    "sinusoid": sinusoid,
    "moving_square": moving_square,
    "stereo_motorcycle": stereo_motorcycle,
}
