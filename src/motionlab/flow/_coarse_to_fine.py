r"""What the flow methods share: one pyramid, one flow resampler, one warp, one five-point derivative.

Lucas-Kanade (:func:`~motionlab.flow.iterative_lucas_kanade`) and Horn-Schunck
(:func:`~motionlab.flow.horn_schunck` with ``levels > 1``) find motions of many pixels the same
way, with :func:`coarse_to_fine`:

1. both frames go into a Gaussian pyramid (:func:`gaussian_pyramid`);
2. at the coarsest level the flow starts at zero (or at a warm start brought down to it);
3. at each level, coarsest first, a *solver* refines the flow: it pulls the second frame back
   onto the first with the current flow (:func:`warp`), linearises brightness constancy around
   it and solves for the whole flow;
4. the flow is resampled to the next finer level, its vectors scaled by the ratio of the grid
   spacings (:func:`resample_flow`), and step 3 repeats down to the image.

The solver is the only thing the methods do not share. It is a function
``solver(J1, J2, U, V) -> (U, V, *extra)`` of one pyramid level; the methods build theirs
with :func:`functools.partial`, binding their own parameters, as scikit-image's
``registration/_optical_flow.py`` does. Whatever the solver returns beyond ``(U, V)`` at the
finest level (Lucas-Kanade's mask of reliable pixels) is passed back to the caller.

The pyramid has two reduction rules, one per ratio between levels. At the octave (``scale=0.5``,
Lucas-Kanade's pyramid, :func:`gaussian_pyramid`'s default) it is Burt and Adelson's REDUCE, as
``cv2.pyrDown``: the 5-tap binomial blur, then every other pixel, so pixel 0 of every level lies
on pixel 0 of the image. At a finer ratio (Horn-Schunck's 0.65) every other pixel is not
available, so the level is resampled bilinearly after a Gaussian blur, as ``cv2.resize`` does,
and the levels' grids are aligned at the image's outer edges instead. :func:`resample_flow` knows
both alignments.

One sampler, :func:`sample`, serves the warp, the octave pyramid's flow resampling and the sparse
tracker: spline interpolation of the given order (bilinear by default) by
``scipy.ndimage.map_coordinates``, with the image extended by repeating its border pixels (the
edge-aligned resampling of the finer pyramid is ``cv2.resize``'s, which is that alignment). The
warp's border rule is written once, in :func:`warp`.

The five-point derivative :math:`(I(x-2) - 8 I(x-1) + 8 I(x+1) - I(x+2)) / 12` of Barron et al.
is in :func:`five_point_derivative`, with its two border rules (Lucas-Kanade falls back to the
pseudocode's central difference, :func:`central_difference`; Horn-Schunck repeats the border).

References
----------
.. [1] P. J. Burt, E. H. Adelson, "The Laplacian Pyramid as a Compact Image Code", IEEE Trans.
   Communications 31(4), 532-540, 1983.
.. [2] J.-Y. Bouguet, "Pyramidal Implementation of the Lucas Kanade Feature Tracker:
   Description of the algorithm", Intel Corporation, 2000.
.. [3] T. Brox, A. Bruhn, N. Papenberg, J. Weickert, "High Accuracy Optical Flow Estimation
   Based on a Theory for Warping", ECCV 2004.
.. [4] D. Sun, S. Roth, M. J. Black, "Secrets of Optical Flow Estimation and Their Principles",
   CVPR 2010.
.. [5] J. L. Barron, D. J. Fleet, S. S. Beauchemin, "Performance of Optical Flow Techniques",
   IJCV 12(1), 43-77, 1994.
"""

from __future__ import annotations

from typing import Callable

import cv2
import numpy as np
from scipy import ndimage

from .._validate import as_float_image, as_image, check_number, check_positive_int, same_shape

__all__ = [
    "coarse_to_fine",
    "gaussian_pyramid",
    "resample_flow",
    "warp",
    "remap_cubic",
    "sample",
    "five_point_derivative",
    "central_difference",
]

#: Burt and Adelson's 5-tap binomial kernel, the blur of the octave pyramid (as cv2.pyrDown's).
BINOMIAL_KERNEL = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0

#: The ratio between pyramid levels whose reduction keeps every other pixel.
OCTAVE = 0.5


# --------------------------------------------------------------------------- the driver

def coarse_to_fine(I1, I2, solver: Callable, levels: int, scale: float = OCTAVE, U0=None, V0=None,
                   finest: Callable | None = None):
    r"""Estimate the flow from ``I1`` to ``I2`` coarse to fine, refining it at each level with ``solver``.

    Parameters
    ----------
    I1, I2 : ndarray (H, W) float
        The frames, already validated (their dtype is kept: the pyramid of float32 frames is float32).
    solver : callable
        ``solver(J1, J2, U, V) -> (U, V, *extra)``: the flow at one level, from the frames of that
        level and the guess ``(U, V)`` (defined on their grid).
    levels : int
        Pyramid levels above the image (0: the image only).
    scale : float
        Size ratio between levels, in (0, 1); see :func:`gaussian_pyramid`.
    U0, V0 : ndarray (H, W), optional
        A warm start on the image's grid (zero by default), brought down to the coarsest level.
    finest : callable, optional
        The solver of the finest level (the image), as ``solver``; by default ``solver`` itself.

    Returns
    -------
    U, V, *extra
        What ``solver`` returns at the finest level.
    """
    pyramid1, pyramid2 = _pyramid(I1, levels, scale), _pyramid(I2, levels, scale)
    coarsest = pyramid1[-1].shape
    if U0 is None:
        U, V = np.zeros(coarsest), np.zeros(coarsest)
    else:
        U, V = _resample_flow(U0, V0, coarsest, OCTAVE ** levels if scale == OCTAVE else None)
    extra = ()
    solvers = [solver] * levels + [finest or solver]
    for J1, J2, level_solver in zip(reversed(pyramid1), reversed(pyramid2), solvers):
        if U.shape != J1.shape:
            U, V = _resample_flow(U, V, J1.shape, 1 / OCTAVE if scale == OCTAVE else None)
        U, V, *extra = level_solver(J1, J2, U, V)
    return (U, V, *extra)


# --------------------------------------------------------------------------- the pyramid

def gaussian_pyramid(image, levels: int, scale: float = OCTAVE):
    r"""Gaussian pyramid: level 0 is the image, each next level blurred and ``scale`` times smaller.

    At the octave (``scale=0.5``, the default) each level is blurred with the 5-tap binomial kernel
    :math:`[1, 4, 6, 4, 1] / 16` and every other pixel is kept, as ``cv2.pyrDown`` (mirrored
    border). At another ratio each level is blurred with a Gaussian of
    :math:`\sigma = 1 / \sqrt{2\,\mathrm{scale}}` (repeated border) and resampled bilinearly to
    ``round(scale * size)`` pixels, as ``cv2.resize``.

    Parameters
    ----------
    image : ndarray (H, W)
        Any real dtype (used as float64).
    levels : int
        Levels above the image, >= 0.
    scale : float
        Size ratio between levels, in (0, 1).

    Returns
    -------
    list of ``levels + 1`` ndarrays, float64, finest first.

    References
    ----------
    .. [1] P. J. Burt, E. H. Adelson, "The Laplacian Pyramid as a Compact Image Code", IEEE Trans.
       Communications 31(4), 532-540, 1983.
    """
    image = as_float_image(image, "image")
    levels = check_positive_int(levels, "levels", minimum=0)
    scale = check_number(scale, "scale", low=0, high=1, low_inclusive=False, high_inclusive=False)
    return _pyramid(image, levels, scale)


def _pyramid(image: np.ndarray, levels: int, scale: float) -> list[np.ndarray]:
    reduce = _reduce_octave if scale == OCTAVE else _reduce_by
    pyramid = [image]
    for _ in range(levels):
        pyramid.append(reduce(pyramid[-1], scale))
    return pyramid


def _reduce_octave(image: np.ndarray, scale: float) -> np.ndarray:
    blurred = ndimage.convolve1d(image, BINOMIAL_KERNEL, axis=0, mode="mirror")
    blurred = ndimage.convolve1d(blurred, BINOMIAL_KERNEL, axis=1, mode="mirror")
    return blurred[::2, ::2]


def _reduce_by(image: np.ndarray, scale: float) -> np.ndarray:
    # The blur before the reduction avoids aliasing; bilinear resampling alone would not.
    sigma = 1.0 / np.sqrt(2.0 * scale)
    height, width = image.shape
    size = (max(1, int(round(width * scale))), max(1, int(round(height * scale))))
    blurred = cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    return cv2.resize(blurred, size, interpolation=cv2.INTER_LINEAR)


# --------------------------------------------------------------------------- sampling

def sample(image: np.ndarray, x: np.ndarray, y: np.ndarray, order: int = 1) -> np.ndarray:
    r"""``image`` at the float positions (x, y), by spline interpolation of ``order`` (1: bilinear).

    Outside the image the border pixels are repeated (bilinear: the positions are clamped).
    The result has the dtype of ``image``.
    """
    return ndimage.map_coordinates(image, [y, x], order=order, mode="nearest", prefilter=order > 1)


def warp(image, U, V, *, order: int = 1, fill=np.nan):
    r"""Backward warping: sample ``image`` at ``(x + U, y + V)``.

    ``warp(I2, U, V)`` brings the second frame back onto the first: where the flow is
    right, the result equals ``I1`` (up to occlusions and lighting changes), so
    ``warp(I2, U, V) - I1`` is the error image.

    The border rule: a point that falls outside the image (beyond the centres of its outer
    pixels), or whose flow is not finite, gets ``fill``; with ``fill=None`` the border pixels
    are repeated instead (the coordinates are clamped, for bilinear sampling), which is what
    the coarse-to-fine solvers use.

    Parameters
    ----------
    image : ndarray (H, W)
        The image to sample (for example the second frame).
    U, V : ndarray (H, W)
        The flow along x and y, defined on the grid of the result.
    order : int
        Spline order of the interpolation: 0 nearest, 1 bilinear (default), 3 bicubic.
    fill : float or None
        Value for points that fall outside the image (NaN by default; ``None`` repeats
        the border).

    Returns
    -------
    ndarray (H, W), float64
    """
    image = as_float_image(image, "image")
    U = as_image(U, "U", ndim=(2,))
    V = as_image(V, "V", ndim=(2,))
    same_shape(U, V, "U", "V")
    same_shape(image, U, "image", "U")
    if order not in (0, 1, 3):
        raise ValueError(f"order must be 0, 1 or 3, got {order!r}")
    return _warp(image, U.astype(np.float64), V.astype(np.float64), order, fill)


def _warp(image, U, V, order, fill):
    """:func:`warp` without the checks; keeps the dtype of ``image`` (float32 in Horn-Schunck)."""
    height, width = image.shape
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    rows, cols = ys + V, xs + U
    out = sample(image, cols, rows, order)
    if fill is not None:
        outside = (rows < 0) | (rows > height - 1) | (cols < 0) | (cols > width - 1) | ~np.isfinite(rows + cols)
        out[outside] = fill
    return out


def remap_cubic(image: np.ndarray, U: np.ndarray, V: np.ndarray, out=None, coordinates=None) -> np.ndarray:
    r"""Backward warping by ``cv2.remap``: bicubic convolution (Keys, ``a = -0.75``), border repeated.

    The fast warp of the robust Horn-Schunck (about ten times faster than the cubic B-spline of
    :func:`warp` at 640x480); no checks, float32 in and out (float64 is computed in float32).
    Positions are clamped as with ``fill=None`` in :func:`warp`. ``out`` (the result) and
    ``coordinates`` (two float32 arrays of the flow's shape) are optional buffers, for callers
    that warp again and again on one grid.

    References
    ----------
    .. [1] R. Keys, "Cubic Convolution Interpolation for Digital Image Processing", IEEE Trans.
       Acoustics, Speech, and Signal Processing 29(6), 1153-1160, 1981.
    """
    height, width = image.shape
    xs, ys = coordinates if coordinates is not None else (np.empty(U.shape, np.float32) for _ in range(2))
    np.add(np.arange(width, dtype=np.float32)[None, :], U, out=xs)
    np.add(np.arange(height, dtype=np.float32)[:, None], V, out=ys)
    np.clip(xs, 0, width - 1, out=xs)
    np.clip(ys, 0, height - 1, out=ys)
    return cv2.remap(image.astype(np.float32, copy=False), xs, ys, cv2.INTER_CUBIC, dst=out,
                     borderMode=cv2.BORDER_REPLICATE)


def resample_flow(U, V, shape, factor: float | None = None):
    r"""The flow ``(U, V)`` on a grid of ``shape`` (finer or coarser), its vectors scaled to that grid.

    Two pyramids, two alignments of their grids:

    - ``factor=None`` (the pyramid at ratios other than 1/2): the grids share their outer edges,
      as ``cv2.resize``; pixel ``t`` of the result samples the field at
      :math:`(t + \tfrac12)\, n / n' - \tfrac12` (``n``, ``n'`` the sizes of the field and the
      result along that axis), and the vectors are multiplied by :math:`n' / n`.
    - ``factor`` given (the octave pyramid, which keeps every other pixel): the grids share pixel 0
      and the result's spacing is ``1 / factor`` of the field's; pixel ``t`` samples the field at
      :math:`t / \mathrm{factor}`, and the vectors are multiplied by ``factor`` (2 for one level up).

    Sampling is bilinear with the border repeated (``cv2.resize`` for the first alignment,
    :func:`sample` for the second).

    Parameters
    ----------
    U, V : ndarray (h, w)
        A flow field in pixels of its own grid.
    shape : tuple (H, W)
        The shape of the result.
    factor : float, optional
        Spacing of the field's grid in pixels of the result's (octave pyramid only).

    Returns
    -------
    U, V : ndarray (H, W)
    """
    U = as_float_image(U, "U")
    V = as_float_image(V, "V")
    same_shape(U, V, "U", "V")
    return _resample_flow(U, V, tuple(shape), factor)


def _resample_flow(U, V, shape, factor):
    (h, w), (H, W) = U.shape, shape
    if factor is None:  # the alignment of cv2.resize, so cv2.resize itself
        return (cv2.resize(U, (W, H), interpolation=cv2.INTER_LINEAR) * (W / w),
                cv2.resize(V, (W, H), interpolation=cv2.INTER_LINEAR) * (H / h))
    X, Y = np.meshgrid(np.arange(W, dtype=np.float64) / factor, np.arange(H, dtype=np.float64) / factor)
    return sample(U, X, Y) * factor, sample(V, X, Y) * factor


# --------------------------------------------------------------------------- derivatives

def central_difference(image: np.ndarray, axis: int) -> np.ndarray:
    r"""The pseudocode's derivative :math:`(I(x+1) - I(x-1)) / 2` along ``axis``.

    One-sided differences on the first and last pixel, as ``np.gradient``; an axis of length 1
    has zero derivative.
    """
    grad = np.zeros_like(image)
    if image.shape[axis] < 2:
        return grad
    a = np.moveaxis(image, axis, 0)
    g = np.moveaxis(grad, axis, 0)
    g[1:-1] = (a[2:] - a[:-2]) / 2.0
    g[0] = a[1] - a[0]
    g[-1] = a[-1] - a[-2]
    return grad


#: The five-point derivative as a correlation kernel on x-2 .. x+2.
FIVE_POINT_KERNEL = np.array([[1.0, -8.0, 0.0, 8.0, -1.0]]) / 12.0
#: Where the five-point stencil leaves the image: the two rules of :func:`five_point_derivative`.
FIVE_POINT_BORDERS = ("central", "replicate")


def five_point_derivative(image: np.ndarray, axis: int, border: str = "central", out=None) -> np.ndarray:
    r"""Barron et al.'s derivative :math:`(I(x-2) - 8 I(x-1) + 8 I(x+1) - I(x+2)) / 12` along ``axis``.

    Its gain stays near 1 up to higher spatial frequencies than the central difference's.

    Parameters
    ----------
    image : ndarray
        Float image; the result has its dtype.
    axis : int
        1 for :math:`I_x` (columns), 0 for :math:`I_y` (rows).
    border : {"central", "replicate"}
        Within two pixels of the border: ``"central"`` uses :func:`central_difference` there
        (Lucas-Kanade's rule: its two derivatives then agree on the border), ``"replicate"``
        extends the image by repeating its border pixels (Horn-Schunck's).
    out : ndarray, optional
        An array of the image's shape and dtype for the result.

    References
    ----------
    .. [1] J. L. Barron, D. J. Fleet, S. S. Beauchemin, "Performance of Optical Flow Techniques",
       IJCV 12(1), 43-77, 1994 (the "4-point central difference").
    """
    if border not in FIVE_POINT_BORDERS:
        raise ValueError(f"border must be one of {', '.join(map(repr, FIVE_POINT_BORDERS))}; got {border!r}")
    kernel = FIVE_POINT_KERNEL if axis == 1 else FIVE_POINT_KERNEL.T
    grad = cv2.filter2D(image, -1, kernel, dst=out, borderType=cv2.BORDER_REPLICATE)  # correlation: no flip
    if border == "central":
        central = central_difference(image, axis)
        band = np.moveaxis(grad, axis, 0)
        band[:2], band[-2:] = np.moveaxis(central, axis, 0)[:2], np.moveaxis(central, axis, 0)[-2:]
    return grad
