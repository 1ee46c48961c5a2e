r"""Horn-Schunck optical flow (unit 4): brightness constancy plus global smoothness.

Horn and Schunck (1981) find the flow ``(u, v)`` that minimises, over the whole image,

.. math::

    E(u, v) = \sum_{x} (I_x u + I_y v + I_t)^2
              + \frac{\alpha^2}{3} \left(\|\nabla u\|^2 + \|\nabla v\|^2\right),

the optical flow constraint (the data term) plus a penalty on the flow's variation
(the smoothness term). ``alpha`` is the module's one meaning of the weight, the discrete one
of :func:`horn_schunck_energy`: there a flow gradient of 1 costs ``alpha**2 / 3`` per pixel, so
the continuous energy's weight is ``alpha / sqrt(3)``. Its Euler-Lagrange equations, with the
Laplacian approximated by ``3 (ū - u)`` (``ū`` a weighted average of the neighbours), give the
Jacobi iteration

.. math::

    u^{k+1} = \bar u^k - I_x \frac{I_x \bar u^k + I_y \bar v^k + I_t}{\alpha^2 + I_x^2 + I_y^2},
    \qquad
    v^{k+1} = \bar v^k - I_y \frac{I_x \bar u^k + I_y \bar v^k + I_t}{\alpha^2 + I_x^2 + I_y^2}.

``levels > 1`` adds what makes the classic method competitive (Sun, Roth & Black,
2010): a coarse-to-fine pyramid, several warps per level (the constraint is
linearised around the current flow, so displacements of many pixels are found), and a
median filter on the flow after each warp. The pyramid, the warp and the derivatives come
from the module the flow methods share, :mod:`motionlab.flow._coarse_to_fine`.

Beyond the paper: ``solver="sor"``, the default on a pyramid, solves the same equations by
successive over-relaxation (the same fixed point in several times fewer sweeps), and :func:`robust_horn_schunck`
replaces the two quadratic penalties by Charbonnier's, the robust estimation of Black &
Anandan (1996), solved by lagged diffusivity as in Brox et al. (2004) and Sun, Roth & Black
(2010, 2014), with a gradient-constancy data term and contrast-normalised frames.

References
----------
.. [1] B. K. P. Horn, B. G. Schunck, "Determining Optical Flow", Artificial
   Intelligence 17, 185-203, 1981.
.. [2] D. Sun, S. Roth, M. J. Black, "Secrets of Optical Flow Estimation and Their
   Principles", CVPR 2010.
.. [3] T. Brox, A. Bruhn, N. Papenberg, J. Weickert, "High Accuracy Optical Flow
   Estimation Based on a Theory for Warping", ECCV 2004 (the warping scheme).
.. [4] M. J. Black, P. Anandan, "The Robust Estimation of Multiple Motions: Parametric and
   Piecewise-Smooth Flow Fields", CVIU 63(1), 75-104, 1996.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

import cv2
import numpy as np

from .._validate import as_float_image, check_number, check_positive_int, same_shape
from ._coarse_to_fine import _warp, coarse_to_fine, five_point_derivative, remap_cubic
from ._arena import Arena
from ._sor import MulticolourSOR

__all__ = [
    "HS_AVERAGE_KERNEL",
    "hs_derivatives",
    "hs_average",
    "horn_schunck_energy",
    "hs_iterate",
    "horn_schunck",
    "pyramid_levels",
    "remove_local_mean",
    "SOLVERS",
    "charbonnier",
    "charbonnier_weight",
    "robust_horn_schunck",
    "ROBUST_DEFAULTS",
    "REFERENCE_CONTRAST",
    "NORMALIZATIONS",
]

#: The weighted neighbourhood average of Horn & Schunck (1981): 1/6 for the four edge
#: neighbours, 1/12 for the four corners, 0 for the centre. The weights sum to 1.
HS_AVERAGE_KERNEL = np.array([[1, 2, 1], [2, 0, 2], [1, 2, 1]], dtype=np.float64) / 12.0

# --------------------------------------------------------------------------- pieces

def hs_derivatives(I1, I2):
    r"""The derivative estimates of Horn & Schunck: averages of first differences over a 2x2x2 cube.

    With rows ``i`` (y), columns ``j`` (x) and frames ``k``,

    .. math::

        I_x \approx \tfrac14 \left[(I_{i,j+1,k} - I_{i,j,k}) + (I_{i+1,j+1,k} - I_{i+1,j,k})
                 + (I_{i,j+1,k+1} - I_{i,j,k+1}) + (I_{i+1,j+1,k+1} - I_{i+1,j,k+1})\right]

    and likewise for ``I_y`` (differences between rows) and ``I_t`` (between frames): the
    derivatives of the trilinear interpolant of the cube's 8 samples at the cube's centre
    ``(i + 1/2, j + 1/2, k + 1/2)``, so all three share one point and one prefilter. The last
    row and column are replicated so that the results have the frames' shape.

    Parameters
    ----------
    I1, I2 : ndarray (H, W)
        Two gray frames, any real dtype (used as float64).

    Returns
    -------
    Ix, Iy, It : ndarray (H, W), float64
    """
    I1 = as_float_image(I1, "I1")
    I2 = as_float_image(I2, "I2")
    same_shape(I1, I2, "I1", "I2")
    a = np.pad(I1, ((0, 1), (0, 1)), mode="edge")
    b = np.pad(I2, ((0, 1), (0, 1)), mode="edge")
    s = a + b  # both frames: the spatial differences are averaged over time too
    Ix = 0.25 * (s[:-1, 1:] - s[:-1, :-1] + s[1:, 1:] - s[1:, :-1])
    Iy = 0.25 * (s[1:, :-1] - s[:-1, :-1] + s[1:, 1:] - s[:-1, 1:])
    d = b - a
    It = 0.25 * (d[:-1, :-1] + d[1:, :-1] + d[:-1, 1:] + d[1:, 1:])
    return Ix, Iy, It


def hs_average(U):
    r"""The weighted neighbourhood average ``ū`` of Horn & Schunck (1981).

    .. math::

        \bar u_{i,j} = \tfrac16 (u_{i-1,j} + u_{i,j+1} + u_{i+1,j} + u_{i,j-1})
                      + \tfrac1{12} (u_{i-1,j-1} + u_{i-1,j+1} + u_{i+1,j+1} + u_{i+1,j-1})

    Outside the image the border values are repeated (a zero-flux boundary).
    ``ū - u`` approximates the Laplacian (times 1/3, on a unit grid).

    Parameters
    ----------
    U : ndarray (H, W)

    Returns
    -------
    ndarray (H, W), float64
    """
    U = as_float_image(U, "U")
    return _average(U)


def _average(U: np.ndarray) -> np.ndarray:
    # cv2.filter2D correlates (no kernel flip); the kernel is symmetric anyway.
    return cv2.filter2D(U, -1, HS_AVERAGE_KERNEL, borderType=cv2.BORDER_REPLICATE)


def _smoothness(U: np.ndarray) -> float:
    """sum_p sum_q w_pq (u_p - u_q)^2 over the 8 neighbours with the kernel's weights."""
    padded = np.pad(U, 1, mode="edge")
    height, width = U.shape
    total = 0.0
    for dy in range(3):
        for dx in range(3):
            weight = HS_AVERAGE_KERNEL[dy, dx]
            if weight:
                total += weight * float(np.sum((padded[dy:dy + height, dx:dx + width] - U) ** 2))
    return total


def horn_schunck_energy(I1, I2, U, V, alpha) -> float:
    r"""The discrete energy that the Jacobi iteration of :func:`horn_schunck` (``levels=1``) minimises.

    .. math::

        E = \sum_p (I_x u_p + I_y v_p + I_t)^2
            + \frac{\alpha^2}{2} \sum_p \sum_q w_{pq} \left[(u_p - u_q)^2 + (v_p - v_q)^2\right]

    with the derivatives of :func:`hs_derivatives` and the weights ``w`` of
    :data:`HS_AVERAGE_KERNEL` (its gradient vanishes exactly where the Jacobi update
    leaves the flow unchanged).

    Parameters
    ----------
    I1, I2 : ndarray (H, W)
        The frames.
    U, V : ndarray (H, W)
        A flow field.
    alpha : float
        The smoothness weight, > 0.

    Returns
    -------
    float
    """
    Ix, Iy, It = hs_derivatives(I1, I2)
    U = as_float_image(U, "U")
    V = as_float_image(V, "V")
    same_shape(Ix, U, "I1", "U")
    same_shape(U, V, "U", "V")
    alpha = check_number(alpha, "alpha", low=0, low_inclusive=False)
    data = float(np.sum((Ix * U + Iy * V + It) ** 2))
    return data + 0.5 * alpha ** 2 * (_smoothness(U) + _smoothness(V))


def remove_local_mean(image, sigma: float = 2.0):
    """The image minus its Gaussian-weighted local mean: ``I - G_sigma * I``.

    A simple form of the structure-texture decomposition that Wedel et al. (2009) and
    Sun, Roth & Black (2010) apply before estimating flow: an additive change of
    brightness (uniform, or slowly varying over the image) disappears, and a
    multiplicative one only scales the remaining texture, so brightness constancy
    holds again to first order. Flat regions become zero, fine texture stays.

    Parameters
    ----------
    image : ndarray (H, W)
        A gray frame.
    sigma : float
        Standard deviation of the Gaussian, in pixels, > 0.

    Returns
    -------
    ndarray (H, W), float64
        Zero-mean texture (add a constant such as 128 to display it).

    References
    ----------
    .. [1] A. Wedel, T. Pock, C. Zach, H. Bischof, D. Cremers, "An Improved Algorithm for
       TV-L1 Optical Flow", Statistical and Geometrical Approaches to Visual Motion
       Analysis, LNCS 5604, 2009.
    """
    image = as_float_image(image, "image")
    sigma = check_number(sigma, "sigma", low=0, low_inclusive=False)
    return image - cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)


def pyramid_levels(shape, *, scale: float = 0.65, min_size: int = 16) -> int:
    """How many pyramid levels fit: shrink by ``scale`` while the smaller side stays >= ``min_size``."""
    levels, side = 1, float(min(shape[:2]))
    while side * scale >= min_size:
        side *= scale
        levels += 1
    return levels


# --------------------------------------------------------------------------- the iteration

def _jacobi(Ix, Iy, It, alpha, num_iter, U, V, tol, callback):
    """The Horn-Schunck Jacobi iteration from (U, V); returns (U, V, iterations run).

    Works in the dtype of ``Ix`` and in preallocated buffers: at 640x480 the
    iteration is bound by memory traffic, not arithmetic.
    """
    dtype = Ix.dtype
    denominator = alpha ** 2 + Ix * Ix + Iy * Iy
    gx, gy = Ix / denominator, Iy / denominator
    U, V = U.astype(dtype, copy=True), V.astype(dtype, copy=True)
    Ubar, Vbar = np.empty_like(U), np.empty_like(V)
    residual, step = np.empty_like(U), np.empty_like(U)
    for k in range(num_iter):
        cv2.filter2D(U, -1, HS_AVERAGE_KERNEL, dst=Ubar, borderType=cv2.BORDER_REPLICATE)
        cv2.filter2D(V, -1, HS_AVERAGE_KERNEL, dst=Vbar, borderType=cv2.BORDER_REPLICATE)
        np.multiply(Ix, Ubar, out=residual)           # Ix ū + Iy v̄ + It
        np.multiply(Iy, Vbar, out=step)
        residual += step
        residual += It
        if tol:
            change = max(float(np.max(np.abs(Ubar - gx * residual - U))),
                         float(np.max(np.abs(Vbar - gy * residual - V))))
        np.multiply(gx, residual, out=step)           # u = ū - Ix (...) / (α² + Ix² + Iy²)
        np.subtract(Ubar, step, out=U)
        np.multiply(gy, residual, out=step)
        np.subtract(Vbar, step, out=V)
        if callback is not None:
            callback(k + 1, U.astype(np.float64), V.astype(np.float64))
        if tol and change < tol:
            return U, V, k + 1
    return U, V, num_iter


#: The nonzero entries of the paper's average as (row offset, column offset, weight).
_HS_NEIGHBOURS = tuple((dy - 1, dx - 1, float(HS_AVERAGE_KERNEL[dy, dx]))
                       for dy in range(3) for dx in range(3) if HS_AVERAGE_KERNEL[dy, dx])

#: The solvers of the Horn-Schunck equations ("auto": Jacobi on one level, SOR on a pyramid).
SOLVERS = ("auto", "jacobi", "sor")


def _solve(Ix, Iy, It, alpha, num_iter, U, V, tol, callback, solver, omega, sor=None, scratch=None):
    """The Horn-Schunck equations from (U, V), by the paper's Jacobi iteration or by SOR (``sor``: the
    :class:`~motionlab.flow._sor.MulticolourSOR` of this grid, made here if None; its data terms in
    ``scratch``'s arrays if given)."""
    if solver == "jacobi":
        return _jacobi(Ix, Iy, It, alpha, num_iter, U, V, tol, callback)
    sor = sor or _hs_sor(Ix.shape, Ix.dtype)
    scratch = scratch or _Scratch(Ix.shape)
    system = [np.multiply(a, b, out=scratch(name, dtype=Ix.dtype)) for name, a, b in (
        ("A11", Ix, Ix), ("A12", Ix, Iy), ("A22", Iy, Iy), ("B1", Ix, It), ("B2", Iy, It))]
    weights = [alpha ** 2 * w for _, _, w in _HS_NEIGHBOURS]
    return sor.solve(*system, weights, U, V, omega, num_iter, tol, callback)


def _hs_sor(shape, dtype, arena=None):
    """The multicolour SOR of Horn & Schunck's 8-neighbour average, on this grid."""
    return MulticolourSOR(shape, dtype, [(dy, dx) for dy, dx, _ in _HS_NEIGHBOURS], clamp=True, arena=arena)


def _solver_defaults(solver, num_iter, fast_warp, levels):
    """The solver, the iterations and the warp that ``"auto"`` and None stand for (see :func:`horn_schunck`)."""
    if solver == "auto":
        solver = "jacobi" if levels == 1 else "sor"
    pyramid_sor = solver == "sor" and levels > 1
    num_iter = (8 if pyramid_sor else 100) if num_iter is None else num_iter
    return solver, check_positive_int(num_iter, "num_iter", minimum=0), pyramid_sor if fast_warp is None else bool(fast_warp)


def _check_solver(solver, omega):
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(map(repr, SOLVERS))}; got {solver!r}")
    return check_number(omega, "omega", low=0, high=2, low_inclusive=False, high_inclusive=False)


def hs_iterate(Ix, Iy, It, alpha: float = 5.0, num_iter: int = 100, *, U0=None, V0=None, tol: float = 0.0,
               callback: Callable | None = None, dtype=np.float64):
    """The Horn-Schunck Jacobi iteration on given derivatives.

    :func:`horn_schunck` with ``levels=1`` is ``hs_iterate(*hs_derivatives(I1, I2), ...)``;
    this function lets other derivative estimates (Sobel, central differences) be
    compared on equal terms.

    Parameters
    ----------
    Ix, Iy, It : ndarray (H, W)
        The derivatives of the brightness along x, y and t.
    alpha, num_iter, U0, V0, tol, callback, dtype
        As for :func:`horn_schunck`.

    Returns
    -------
    U, V : ndarray (H, W), float64
    """
    Ix = as_float_image(Ix, "Ix")
    Iy = as_float_image(Iy, "Iy")
    It = as_float_image(It, "It")
    same_shape(Ix, Iy, "Ix", "Iy")
    same_shape(Ix, It, "Ix", "It")
    alpha = check_number(alpha, "alpha", low=0, low_inclusive=False)
    num_iter = check_positive_int(num_iter, "num_iter", minimum=0)
    tol = check_number(tol, "tol", low=0)
    dtype = _check_dtype(dtype)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    U, V = _initial_flow(U0, V0, Ix.shape)
    U, V, _ = _jacobi(Ix.astype(dtype), Iy.astype(dtype), It.astype(dtype), alpha, num_iter, U, V, tol, callback)
    return U.astype(np.float64), V.astype(np.float64)


def _check_dtype(dtype):
    if dtype not in (np.float32, np.float64, np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype must be np.float32 or np.float64, got {dtype!r}")
    return np.dtype(dtype)


def _initial_flow(U0, V0, shape):
    if (U0 is None) != (V0 is None):
        raise ValueError("U0 and V0 must be given together (a warm start needs both components)")
    if U0 is None:
        return np.zeros(shape), np.zeros(shape)
    U0 = as_float_image(U0, "U0")
    V0 = as_float_image(V0, "V0")
    if U0.shape != shape:
        raise ValueError(f"U0 must have the frames' shape {shape}, got {U0.shape}")
    same_shape(U0, V0, "U0", "V0")
    return U0.copy(), V0.copy()


def horn_schunck(I1, I2, alpha: float = 5.0, num_iter: int | None = None, levels=1, *, warps: int = 3,
                 median_size: int = 5, scale: float = 0.65, U0=None, V0=None, tol: float = 0.0,
                 callback: Callable | None = None, dtype=np.float32, solver: str = "auto",
                 omega: float = 1.8, fast_warp: bool | None = None):
    r"""Dense optical flow by the method of Horn & Schunck (1981), optionally coarse to fine.

    With ``levels=1`` this is the paper's method: the derivative estimates of
    :func:`hs_derivatives`, then ``num_iter`` Jacobi iterations

    .. math::

        u \leftarrow \bar u - I_x \frac{I_x \bar u + I_y \bar v + I_t}{\alpha^2 + I_x^2 + I_y^2},
        \qquad
        v \leftarrow \bar v - I_y \frac{I_x \bar u + I_y \bar v + I_t}{\alpha^2 + I_x^2 + I_y^2}

    from ``(U0, V0)`` (zero by default), with the weighted average of :func:`hs_average`.
    It assumes motions below about one pixel.

    With ``levels > 1`` (or ``"auto"``) the frames are put in a Gaussian pyramid
    (each level ``scale`` times the size of the one below). At each level, from the
    coarsest, the flow of the level above is upsampled, and ``warps`` times: the second
    frame is warped by the current flow, the constraint is linearised around it
    (``I_t`` becomes ``I_2(x + w) - I_1(x) - ∇I · w``, derivatives by five-point central
    differences averaged over the first and the warped frame), ``num_iter`` sweeps of the
    solver refine the flow, and a ``median_size`` median filter removes outliers
    (Sun, Roth & Black, 2010). Pixels warped outside the image get no data term. By default a
    pyramid solves by SOR, 8 sweeps per warp, and warps by bicubic convolution: the same
    energy as the Jacobi iteration, several times faster; ``solver="jacobi"`` (100 iterations
    per warp by default, the cubic B-spline warp) is the scheme of notebook 04's exercises.

    Parameters
    ----------
    I1, I2 : ndarray (H, W)
        Two gray frames, in grey levels (0-255 for 8-bit frames); any real dtype.
    alpha : float
        The smoothness weight, > 0, in grey levels: in the discrete energy a flow gradient of 1
        costs alpha**2 / 3 per pixel, as much as a brightness error of alpha / sqrt(3) (the
        continuous energy's alpha is alpha / sqrt(3)). Larger is smoother.
        The default suits 8-bit frames; scale it with the intensity range
        (``alpha / 255`` for frames in [0, 1]).
    num_iter : int, optional
        Iterations (per warp and level when ``levels > 1``), >= 0. By default 100 Jacobi
        iterations, or 8 SOR sweeps on a pyramid (each warp starts from the flow of the last),
        100 on one level.
    levels : int or "auto"
        Pyramid levels; 1 is the classic single-scale method. ``"auto"`` uses as many as
        keep the smaller side >= 16 pixels (:func:`pyramid_levels`).
    warps : int
        Warps per pyramid level (``levels > 1`` only), >= 1.
    median_size : int
        Size of the median filter applied to the flow after each warp (``levels > 1``
        only); 1 disables it. Odd, 1, 3 or 5.
    scale : float
        Size ratio between pyramid levels, in (0, 1); the default 0.65 is finer than the
        octave. 0.5 gives the octave pyramid of :func:`~motionlab.flow.gaussian_pyramid`
        (Burt and Adelson's), any other ratio a Gaussian blur and a bilinear resize.
    U0, V0 : ndarray (H, W), optional
        Initial flow (a warm start), for example the result of a previous call.
    tol : float
        Stop early when no component changes by more than ``tol`` pixels in an
        iteration (0: always run ``num_iter`` iterations).
    callback : callable, optional
        ``callback(k, U, V)`` after each Jacobi iteration (``levels=1``), for
        convergence plots.
    dtype : np.float32 or np.float64
        The precision of the iteration. float32 (the default) moves half the bytes, and
        the iteration is bound by memory traffic (``benchmarks/REPORT.md`` times both);
        its results differ from float64's by rounding only.
    solver : {"auto", "jacobi", "sor"}
        ``"auto"`` (the default): ``"jacobi"`` on one level, ``"sor"`` on a pyramid.
        ``"jacobi"`` is the paper's iteration above. ``"sor"`` solves the same
        equations, :math:`I_x (I_x u + I_y v + I_t) = \alpha^2 (\bar u - u)` and its twin in
        ``v``, by successive over-relaxation: the pixels in four colour classes (row and column
        parity, so that no two pixels of a class are neighbours), each class solved pixel by
        pixel (a 2x2 system) from its neighbours' latest values and over-relaxed by ``omega``.
        Same fixed point, reached in several times fewer iterations; ``callback`` is called
        after each full sweep.
    omega : float
        The over-relaxation factor of ``solver="sor"``, in (0, 2); 1 is Gauss-Seidel.
    fast_warp : bool, optional
        ``levels > 1`` only: warp by ``cv2.remap``'s bicubic convolution instead of the cubic
        B-spline of :func:`~motionlab.flow.warp` (about ten times faster, slightly different
        interpolation). By default with ``solver="sor"``, not with ``"jacobi"``.

    Returns
    -------
    U, V : ndarray (H, W), float64
        The flow along x (columns) and along y (rows), dense (no NaN).

    See Also
    --------
    robust_horn_schunck : Charbonnier penalties, a texture data term and contrast-invariant weights.

    References
    ----------
    .. [1] B. K. P. Horn, B. G. Schunck, "Determining Optical Flow", Artificial
       Intelligence 17, 185-203, 1981.
    .. [2] D. Sun, S. Roth, M. J. Black, "Secrets of Optical Flow Estimation and Their
       Principles", CVPR 2010.
    .. [3] D. M. Young, "Iterative Methods for Solving Partial Difference Equations of
       Elliptic Type", Trans. AMS 76, 92-111, 1954 (successive over-relaxation).

    Examples
    --------
    >>> U, V = horn_schunck(frame1, frame2)                     # doctest: +SKIP
    >>> U, V = horn_schunck(frame1, frame2, levels="auto")      # large motions, by SOR
    >>> U, V = horn_schunck(frame1, frame2, levels="auto", solver="jacobi")   # the notebook's scheme
    """
    I1 = as_float_image(I1, "I1")
    I2 = as_float_image(I2, "I2")
    same_shape(I1, I2, "I1", "I2")
    alpha = check_number(alpha, "alpha", low=0, low_inclusive=False)
    tol = check_number(tol, "tol", low=0)
    if isinstance(levels, str):
        if levels != "auto":
            raise ValueError(f"levels must be a positive integer or 'auto', got {levels!r}")
    else:
        levels = check_positive_int(levels, "levels")
    warps = check_positive_int(warps, "warps")
    median_size = check_positive_int(median_size, "median_size")
    if median_size not in (1, 3, 5):
        raise ValueError(f"median_size must be 1, 3 or 5, got {median_size}")
    scale = check_number(scale, "scale", low=0, high=1, low_inclusive=False, high_inclusive=False)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    dtype = _check_dtype(dtype)
    omega = _check_solver(solver, omega)
    U, V = _initial_flow(U0, V0, I1.shape)
    if levels == "auto":
        levels = pyramid_levels(I1.shape, scale=scale)
    solver, num_iter, fast_warp = _solver_defaults(solver, num_iter, fast_warp, levels)
    if levels == 1:
        Ix, Iy, It = (d.astype(dtype) for d in hs_derivatives(I1, I2))
        U, V, _ = _solve(Ix, Iy, It, alpha, num_iter, U, V, tol, callback, solver, omega)
    else:
        level = partial(_warped_horn_schunck, alpha=alpha, num_iter=num_iter, warps=warps,
                        median_size=median_size, tol=tol, solver=solver, omega=omega, fast_warp=fast_warp,
                        arena=Arena())
        U, V = coarse_to_fine(I1.astype(dtype), I2.astype(dtype), level, levels - 1, scale,
                              U.astype(dtype), V.astype(dtype))
    return U.astype(np.float64), V.astype(np.float64)


# --------------------------------------------------------------------------- coarse to fine

def _gradient(image, out=(None, None)):
    """Ix, Iy by the five-point derivative, the border repeated (into the pair ``out`` if given)."""
    return tuple(five_point_derivative(image, axis, "replicate", out=o) for axis, o in zip((1, 0), out))


def _median(U, V, size, scratch):
    """Both components through a ``size`` median filter, into ``scratch``'s arrays.

    One cv2.medianBlur of the two-channel image (it filters the channels apart) takes little more
    than half the time of two.
    """
    if size == 1:
        return U, V
    pair = [U.astype(np.float32, copy=False), V.astype(np.float32, copy=False)]
    both = cv2.medianBlur(cv2.merge(pair, scratch("pair", channels=2)), size, scratch("median", channels=2))
    return tuple(cv2.extractChannel(both, k, scratch("flow", k)).astype(U.dtype, copy=False) for k in (0, 1))


def _warped_horn_schunck(J1, J2, U, V, *, alpha, num_iter, warps, median_size, tol, solver="jacobi",
                         omega=1.0, fast_warp=False, arena):
    """The solver of one pyramid level: ``warps`` times, a warp, Jacobi iterations, a median filter. Its
    arrays come from ``arena`` (reset first: the level before is done with it, once its flow is copied out)."""
    U, V = U.copy(), V.copy()
    arena.reset()
    scratch = _Scratch(J1.shape, arena)
    gradient1 = _gradient(J1, out=(scratch("first gradient", 0, dtype=J1.dtype), scratch("first gradient", 1, dtype=J1.dtype)))
    sor = _hs_sor(J1.shape, J1.dtype, arena) if solver == "sor" else None
    for _ in range(warps):
        U, V = _warp_step(J1, J2, gradient1, U, V, alpha, num_iter, tol, solver, omega, fast_warp, sor, scratch)
        U, V = _median(U, V, median_size, scratch)
    return U, V


def _inside(shape, U, V, scratch):
    """Pixels whose warped position stays inside the image: 1 there, 0 elsewhere (``U``'s dtype).

    ``0 <= x + U <= W - 1`` is tested as ``-x <= U <= W - 1 - x``: exact, where the sum in ``U``'s
    precision would round.
    """
    inside, test = scratch("inside", dtype=bool), scratch("inside, test", dtype=bool)
    inside.fill(True)
    for F, grid in ((U, np.arange(shape[1], dtype=U.dtype)[None, :]), (V, np.arange(shape[0], dtype=V.dtype)[:, None])):
        inside &= np.greater_equal(F, -grid, out=test)
        inside &= np.less_equal(F, grid.size - 1 - grid, out=test)
    mask = scratch("inside mask", dtype=U.dtype)
    np.copyto(mask, inside)
    return mask


def _warp_step(J1, J2, gradient1, U, V, alpha, num_iter, tol, solver, omega, fast_warp, sor, scratch):
    """One warp: linearise brightness constancy around (U, V) and iterate on the whole flow.

    With ``J2w = J2(x + U, y + V)``, the constraint for the flow ``(u, v)`` is
    ``Ix (u - U) + Iy (v - V) + (J2w - J1) = 0``: the classic one with
    ``It = J2w - J1 - Ix U - Iy V``, so the same Jacobi update applies to ``(u, v)``,
    and the smoothness term acts on the whole flow, not on the increment.
    """
    array = partial(scratch, dtype=J1.dtype)
    if fast_warp:
        J2w = remap_cubic(J2, U, V, coordinates=(scratch("x"), scratch("y"))).astype(J2.dtype, copy=False)
    else:
        J2w = _warp(J2, U, V, 3, None)
    inside = _inside(J1.shape, U, V, scratch)
    # derivatives averaged over the first and the warped second frame; none outside the image
    Ix, Iy = _gradient(J2w, out=(array("Ix"), array("Iy")))
    for first, mean in zip(gradient1, (Ix, Iy)):
        mean += first
        mean *= 0.5
        mean *= inside
    It, product = np.subtract(J2w, J1, out=array("It")), array("product")
    It *= inside
    It -= np.multiply(Ix, U, out=product)
    It -= np.multiply(Iy, V, out=product)
    U, V, _ = _solve(Ix, Iy, It, alpha, num_iter, U, V, tol, None, solver, omega, sor, scratch)
    return U, V


# --------------------------------------------------------------------------- robust

#: The defaults of :func:`robust_horn_schunck`: the best point, over Middlebury's eight training sequences,
#: the course's generated ones and notebook 04's occlusion and lighting scenes, of the grid whose
#: leave-one-out error ``benchmarks/bench_horn_schunck.py`` reports (``benchmarks/REPORT.md``).
ROBUST_DEFAULTS = dict(smoothness=2.0, epsilon=0.003, data_epsilon=0.003, texture=0.0, texture_sigma=2.0,
                       structure_weight=0.0, gradient_weight=1.0, scale=0.65, normalize="each")

#: The ways :func:`robust_horn_schunck` normalises the frames' contrast.
NORMALIZATIONS = ("both", "each", False)

#: The contrast the frames are normalised to: their standard deviation, in grey levels (a typical
#: photograph's).
REFERENCE_CONTRAST = 50.0


def charbonnier(s2, epsilon: float = 0.01, exponent: float = 0.5):
    r"""The generalized Charbonnier penalty :math:`\psi(s^2) = (s^2 + \epsilon^2)^a`.

    With ``exponent`` :math:`a = 1/2` it is the Charbonnier penalty, a differentiable
    :math:`|s|`: quadratic for :math:`|s| \ll \epsilon`, linear beyond, so one large residual
    costs in proportion to its size, not to its square. Sun, Roth & Black (2010) find
    :math:`a = 0.45` slightly better on Middlebury (no longer convex).

    Parameters
    ----------
    s2 : ndarray
        Squared residuals :math:`s^2`, >= 0.
    epsilon : float
        The scale below which the penalty is quadratic, > 0 (units of ``s``).
    exponent : float
        :math:`a`, in (0, 1]; 1 is the quadratic penalty plus a constant.

    Returns
    -------
    ndarray

    References
    ----------
    .. [1] P. Charbonnier, L. Blanc-Féraud, G. Aubert, M. Barlaud, "Two Deterministic Half-Quadratic
       Regularization Algorithms for Computed Imaging", ICIP 1994.
    .. [2] D. Sun, S. Roth, M. J. Black, "Secrets of Optical Flow Estimation and Their Principles",
       CVPR 2010.
    """
    return (np.asarray(s2) + epsilon ** 2) ** exponent


def charbonnier_weight(s2, epsilon: float = 0.01, exponent: float = 0.5, *, out=None):
    r"""The weight :math:`\psi'(s^2) = a (s^2 + \epsilon^2)^{a - 1}` of iteratively reweighted least squares.

    Lagged diffusivity (Brox et al. 2004) minimises :math:`\sum \psi(s^2)` by freezing
    :math:`\psi'` at the current estimate and solving the weighted quadratic problem
    :math:`\sum \psi'(s_0^2)\, s^2`, whose gradient agrees with the robust one there. For the
    Charbonnier penalty the weight is :math:`1 / (2\sqrt{s^2 + \epsilon^2})`: a residual ten
    times larger gets a tenth of the weight. Parameters as for :func:`charbonnier`; ``out``, an
    optional float array of the shape of ``s2`` for the result (it may be ``s2`` itself).
    """
    shifted = np.add(s2, epsilon ** 2, out=out)
    if exponent == 0.5:                      # Charbonnier's: a square root is several times cheaper than a power
        return np.divide(0.5, np.sqrt(shifted, out=out), out=out)
    return np.multiply(np.power(shifted, exponent - 1.0, out=out), exponent, out=out)


def robust_horn_schunck(I1, I2, smoothness: float | None = None, *, epsilon: float | None = None,
                        data_epsilon: float | None = None, exponent: float = 0.5, texture: float | None = None,
                        texture_sigma: float | None = None, structure_weight: float | None = None,
                        gradient_weight: float | None = None, normalize=None, levels="auto",
                        scale: float | None = None, warps: int = 3, finest_warps: int | None = None, reweights: int = 1,
                        num_iter: int = 10,
                        omega: float = 1.8, median_size: int = 5, tol: float = 0.0, U0=None, V0=None):
    r"""Horn-Schunck with robust (Charbonnier) penalties, coarse to fine, solved by lagged diffusivity.

    The energy, at each pyramid level and linearised around the current flow ``w0``, is

    .. math::

        E(w) = \sum_p \psi\big(\rho_p(w)^2\big)
               + \gamma \sum_p \psi\big(\|\rho^\nabla_p(w)\|^2\big)
               + \lambda \sum_{p \sim q} \psi\big(\|w_p - w_q\|^2\big)

    with :math:`\psi` the generalized Charbonnier penalty (:func:`charbonnier`),
    :math:`\rho = I_2(x + w_0) - I_1 + \nabla I \cdot (w - w_0)` the linearised brightness
    residual, :math:`\rho^\nabla` the same for the gradient (gradient constancy, Brox et al.
    2004; weight ``gradient_weight`` :math:`\gamma`), and the last sum over the pairs of
    4-neighbours. Horn & Schunck's energy is the same with :math:`\psi(s^2) = s^2` everywhere: a
    quadratic penalty, the textbook non-robust estimator (Black & Anandan 1996), which lets one
    occluded pixel or one highlight pull the flow of its whole neighbourhood.

    Lagged diffusivity (iteratively reweighted least squares): ``reweights`` times per warp the
    weights :math:`\psi'` (:func:`charbonnier_weight`) are frozen at the current flow, and the
    resulting weighted Horn-Schunck system is solved by ``num_iter`` sweeps of multicolour SOR.
    After each warp a ``median_size`` median filter cleans the flow (Sun, Roth & Black 2010).

    Before matching, the frames are normalised to the contrast :data:`REFERENCE_CONTRAST`
    (``normalize``): the flow of ``(c I1, c I2)`` is the flow of ``(I1, I2)``, and
    ``smoothness`` and ``epsilon`` keep their meaning from one image to the next (a
    contrast-invariant weight, unlike Horn-Schunck's α in grey levels). With the default
    ``"each"``, each frame loses its mean and is scaled on its own, which cancels a global gain
    and offset between them (a lamp switched on); gradient constancy discounts what remains of
    a smooth change. Optionally, at each pyramid level, each frame loses ``texture`` times its
    Gaussian local mean (a structure-texture decomposition, Wedel et al. 2009), with a second,
    ``structure_weight`` brightness term on the frames themselves.

    The defaults (:data:`ROBUST_DEFAULTS`: Charbonnier on all terms, ``smoothness`` 2,
    ``epsilon`` 0.003, gradient constancy of weight 1, each frame normalised on its own, no
    texture term, pyramid ratio 0.65, 3 warps per level, 10 sweeps) were
    chosen on a small grid; ``benchmarks/REPORT.md`` gives its leave-one-out error, and the peers'
    on the same sequences.

    Parameters
    ----------
    I1, I2 : ndarray (H, W)
        Two gray frames, any real dtype and any intensity scale.
    smoothness : float, optional
        :math:`\lambda` > 0, in normalised grey levels per pixel of flow difference.
    epsilon : float, optional
        The Charbonnier scale of the smoothness term, pixels, > 0.
    data_epsilon : float, optional
        The Charbonnier scale of the data terms, normalised grey levels, > 0: residuals well
        below it are penalised quadratically, so a pattern of lower contrast than this (what the
        pyramid's blur leaves of a fine texture) pulls the flow little.
    exponent : float
        The penalty's exponent :math:`a` in (0, 1]; 0.5 is Charbonnier's, 1 the quadratic.
    texture : float, optional
        Share of the local mean removed, in [0, 1]; 0 matches the frames themselves.
    texture_sigma : float, optional
        Standard deviation of the local mean's Gaussian, pixels of the pyramid level, > 0.
    structure_weight : float, optional
        With ``texture``, the weight >= 0 of a second brightness-constancy term on the frames
        themselves: where the texture is flat, their shading still guides the flow, and where a
        lighting change breaks it, the Charbonnier penalty bounds its pull.
    gradient_weight : float, optional
        :math:`\gamma` >= 0; 0 leaves gradient constancy out.
    normalize : {"both", "each", False}, optional
        ``"both"``: scale the two frames by one factor to :data:`REFERENCE_CONTRAST` (contrast
        invariance). ``"each"``: subtract each frame's mean and scale each to that contrast on its
        own, which also cancels a global gain and offset between the frames (a lamp switched on).
        False keeps their grey levels.
    levels : int or "auto"
        Pyramid levels (``"auto"``: as many as keep the smaller side >= 16 px).
    scale : float, optional
        Size ratio between levels, in (0, 1).
    warps, reweights, num_iter : int
        Warps per level, weight updates per warp, SOR sweeps per weight update, >= 1.
    finest_warps : int, optional
        Warps at the finest level, >= 1 (default: ``warps``). That level, the image itself, takes
        more than half of the time; one warp there instead of three saves about a third of it,
        but with one weight update there the flow's discontinuities stay blurred (a larger error
        at motion boundaries).
    omega : float
        SOR's over-relaxation factor, in (0, 2).
    median_size : int
        1, 3 or 5; 1 disables the median filter.
    tol : float
        Stop a weight update's sweeps when no component changes by more than ``tol`` px.
    U0, V0 : ndarray (H, W), optional
        A warm start.

    Defaults of ``None`` are :data:`ROBUST_DEFAULTS`.

    Returns
    -------
    U, V : ndarray (H, W), float64

    References
    ----------
    .. [1] M. J. Black, P. Anandan, "The Robust Estimation of Multiple Motions: Parametric and
       Piecewise-Smooth Flow Fields", CVIU 63(1), 75-104, 1996.
    .. [2] T. Brox, A. Bruhn, N. Papenberg, J. Weickert, "High Accuracy Optical Flow Estimation
       Based on a Theory for Warping", ECCV 2004.
    .. [3] D. Sun, S. Roth, M. J. Black, "Secrets of Optical Flow Estimation and Their
       Principles", CVPR 2010.
    .. [4] D. Sun, S. Roth, M. J. Black, "A Quantitative Analysis of Current Practices in Optical
       Flow Estimation and the Principles Behind Them", IJCV 106(2), 115-137, 2014.
    .. [5] A. Wedel, T. Pock, C. Zach, H. Bischof, D. Cremers, "An Improved Algorithm for TV-L1
       Optical Flow", Statistical and Geometrical Approaches to Visual Motion Analysis, LNCS 5604,
       2009.
    """
    I1 = as_float_image(I1, "I1")
    I2 = as_float_image(I2, "I2")
    same_shape(I1, I2, "I1", "I2")
    p = {k: ROBUST_DEFAULTS[k] if v is None else v for k, v in dict(
        smoothness=smoothness, epsilon=epsilon, data_epsilon=data_epsilon, texture=texture,
        texture_sigma=texture_sigma, structure_weight=structure_weight, gradient_weight=gradient_weight,
        scale=scale, normalize=normalize).items()}
    lam = check_number(p["smoothness"], "smoothness", low=0, low_inclusive=False)
    epsilon = check_number(p["epsilon"], "epsilon", low=0, low_inclusive=False)
    data_epsilon = check_number(p["data_epsilon"], "data_epsilon", low=0, low_inclusive=False)
    exponent = check_number(exponent, "exponent", low=0, high=1, low_inclusive=False)
    texture = check_number(p["texture"], "texture", low=0, high=1)
    sigma = check_number(p["texture_sigma"], "texture_sigma", low=0, low_inclusive=False)
    gamma = check_number(p["gradient_weight"], "gradient_weight", low=0)
    structure_weight = check_number(p["structure_weight"], "structure_weight", low=0)
    scale = check_number(p["scale"], "scale", low=0, high=1, low_inclusive=False, high_inclusive=False)
    finest_warps = warps if finest_warps is None else finest_warps
    warps, finest_warps, reweights, num_iter = (check_positive_int(x, name) for x, name in (
        (warps, "warps"), (finest_warps, "finest_warps"), (reweights, "reweights"), (num_iter, "num_iter")))
    omega = _check_solver("sor", omega)
    median_size = check_positive_int(median_size, "median_size")
    if median_size not in (1, 3, 5):
        raise ValueError(f"median_size must be 1, 3 or 5, got {median_size}")
    tol = check_number(tol, "tol", low=0)
    if isinstance(levels, str):
        if levels != "auto":
            raise ValueError(f"levels must be a positive integer or 'auto', got {levels!r}")
        levels = pyramid_levels(I1.shape, scale=scale)
    else:
        levels = check_positive_int(levels, "levels")
    if p["normalize"] not in NORMALIZATIONS:
        raise ValueError(f"normalize must be one of {', '.join(map(repr, NORMALIZATIONS))}; got {p['normalize']!r}")
    U, V = _initial_flow(U0, V0, I1.shape)
    J1, J2 = _normalize(I1, I2, p["normalize"])
    level = partial(_robust_level, texture=texture, sigma=sigma, structure_weight=structure_weight, lam=lam,
                    epsilon=epsilon, data_epsilon=data_epsilon, exponent=exponent, gamma=gamma, warps=warps,
                    reweights=reweights, num_iter=num_iter, omega=omega, median_size=median_size, tol=tol, arena=Arena())
    U, V = coarse_to_fine(J1, J2, level, levels - 1, scale, U.astype(np.float32), V.astype(np.float32),
                          finest=partial(level, warps=finest_warps))
    return U.astype(np.float64), V.astype(np.float64)


def _normalize(I1, I2, normalize):
    """The frames at the reference contrast: scaled together ("both"), or each minus its mean and
    scaled on its own ("each"); as they are (False). float32."""
    if normalize == "each":
        return _normalized(I1 - np.mean(I1)), _normalized(I2 - np.mean(I2))
    if normalize:
        return _normalized(I1, I2)
    return I1.astype(np.float32), I2.astype(np.float32)


def _local_mean(image, sigma):
    return cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)


def _normalized(*frames):
    """The frames scaled by one factor, so that their joint standard deviation is the reference contrast."""
    spread = float(np.std(frames[0] if len(frames) == 1 else np.stack(frames)))
    factor = REFERENCE_CONTRAST / spread if spread > 0 else 1.0
    scaled = tuple(np.multiply(frame, factor, dtype=np.float32) for frame in frames)
    return scaled if len(scaled) > 1 else scaled[0]


def _texture(J1, J2, texture, sigma):
    """Both frames minus ``texture`` times their Gaussian local mean."""
    if not texture:
        return J1, J2
    return J1 - texture * _local_mean(J1, sigma), J2 - texture * _local_mean(J2, sigma)


def _edge_weights(U, V, epsilon, exponent, lam, scratch):
    """``lam`` times the IRLS weights of the smoothness term, of the pair of each pixel and its neighbour in
    each direction of :data:`_PAIRS` (0 where that neighbour is beyond the border).

    Computed on the flattened images, where the pair of pixels ``i`` and ``i + step`` is contiguous
    (NumPy is several times slower on the strided views of the columns); the pairs that wrap around
    a row end are then cut.
    """
    height, width = U.shape
    u, v = U.ravel(), V.ravel()
    coefficients = []
    for axis, step in ((1, 1), (0, width)):
        weight, difference = scratch("edge weight", axis), scratch("edge difference").ravel()
        n = u.size - step
        s2 = np.subtract(u[step:], u[:n], out=weight.ravel()[:n])      # |w_q - w_p|^2 of each pair p, q
        np.multiply(s2, s2, out=s2)
        cv2.accumulateSquare(np.subtract(v[step:], v[:n], out=difference[:n]), s2)
        charbonnier_weight(s2, epsilon, exponent, out=s2)
        s2 *= lam
        weight[(slice(None), -1) if axis == 1 else (-1, slice(None))] = 0
        coefficients.append(weight)
    return coefficients


def _hessian(g, out):
    """Ixx, Ixy, Iyy from the gradient (Ix, Iy), into the three arrays ``out``."""
    return (five_point_derivative(g[0], axis=1, border="replicate", out=out[0]),
            five_point_derivative(g[0], axis=0, border="replicate", out=out[1]),
            five_point_derivative(g[1], axis=0, border="replicate", out=out[2]))


def _linearised(J1, J2, U, V, gradient_constancy, scratch, channel=0):
    """The rows ``(a, b, c, r)`` of the linearised residuals ``a u + b v + c`` of one pair of frames around
    (U, V), ``r`` their value at (U, V).

    Brightness constancy, one row; with ``gradient_constancy``, gradient constancy, two more (returned
    apart). The derivatives are those of the mean of the first and the warped second frame, which the
    five-point filter, being linear, gives as the mean of theirs; likewise the gradient of the
    brightness residual is the gradient's residual. The arrays are ``scratch``'s, named by ``channel``.
    """
    J2w = remap_cubic(J2, U, V, out=scratch("warped", channel), coordinates=(scratch("x"), scratch("y")))
    mean = cv2.addWeighted(J1, 0.5, J2w, 0.5, 0, dst=scratch("mean", channel))
    Ix, Iy = _gradient(mean, out=(scratch("gradient", 0, channel), scratch("gradient", 1, channel)))
    residual = np.subtract(J2w, J1, out=scratch("residual", channel))          # at (U, V)
    brightness = [(Ix, Iy, _constant(residual, Ix, Iy, U, V, scratch("c", 0, channel)), residual)]
    if not gradient_constancy:
        return brightness, []
    Ixx, Ixy, Iyy = _hessian((Ix, Iy), out=tuple(scratch("hessian", k, channel) for k in range(3)))
    Rx, Ry = _gradient(residual, out=(scratch("gradient residual", 0, channel), scratch("gradient residual", 1, channel)))
    return brightness, [(Ixx, Ixy, _constant(Rx, Ixx, Ixy, U, V, scratch("c", 1, channel)), Rx),
                        (Ixy, Iyy, _constant(Ry, Ixy, Iyy, U, V, scratch("c", 2, channel)), Ry)]


def _constant(residual, a, b, U, V, out):
    """``residual - a U - b V``: the constant of a residual linearised around (U, V), into ``out``."""
    np.multiply(a, U, out=out)
    cv2.accumulateProduct(b, V, out)
    return np.subtract(residual, out, out=out)


class _Scratch:
    """The named arrays of one pyramid level's grid, from an :class:`~motionlab.flow._arena.Arena` (its
    own by default), reused by every warp of the level."""

    def __init__(self, shape, arena: Arena | None = None):
        self.shape, self.arena = tuple(shape), arena or Arena()

    def __call__(self, *name, dtype=np.float32, channels: int = 1):
        """The array called ``name``, of the grid's shape (times ``channels``) and ``dtype``."""
        return self.arena(*name, shape=self.shape + ((channels,) if channels > 1 else ()), dtype=dtype)


def _robust_level(J1, J2, U, V, *, texture, sigma, structure_weight, lam, epsilon, data_epsilon, exponent, gamma,
                  warps, reweights, num_iter, omega, median_size, tol, arena):
    """One pyramid level of :func:`robust_horn_schunck`: the texture, then warps, weight updates, SOR sweeps,
    a median. Its arrays come from ``arena``, reset first: the level before is done with it (its flow, which
    ``coarse_to_fine`` passes on as it is when two levels have one shape, is copied out first)."""
    U, V = U.astype(np.float32), V.astype(np.float32)
    arena.reset()
    scratch = _Scratch(J1.shape, arena)
    T1, T2 = _texture(J1, J2, texture, sigma)
    channels = [(T1, T2, 1.0)] + ([(J1, J2, structure_weight)] if texture and structure_weight else [])
    sor = MulticolourSOR(U.shape, np.float32, _PAIRS, clamp=False, symmetric=True, arena=arena)
    system = arena("system", shape=(5, *J1.shape))           # A11, A12, A22, B1, B2, reused by every update
    for _ in range(warps):
        inside = _inside(J1.shape, U, V, scratch)
        terms = []                                    # (weight, rows) penalised as psi(sum of the rows' squares)
        for k, (K1, K2, weight) in enumerate(channels):    # gradient constancy on the first channel
            brightness, gradient = _linearised(K1, K2, U, V, bool(gamma) and k == 0, scratch, k)
            terms.append((weight, brightness))
            if gradient:
                terms.append((gamma, gradient))
        for update in range(reweights):
            _data_system(terms, U, V, inside, data_epsilon, exponent, system, scratch, at_linearisation=update == 0)
            coefficients = _edge_weights(U, V, epsilon, exponent, lam, scratch)
            U, V, _ = sor.solve(*system, coefficients, U, V, omega, num_iter, tol,
                                out=(scratch("solved", 0), scratch("solved", 1)))
        U, V = _median(U, V, median_size, scratch)
    return U, V


#: The pairs of the robust smoothness term, each pixel and its neighbour in these directions (the
#: 4-neighbourhood), in the order of its coefficients.
_PAIRS = ((0, 1), (1, 0))


def _data_system(terms, U, V, inside, epsilon, exponent, system, scratch, at_linearisation=False):
    """The weighted least squares of the data terms, their weights frozen at (U, V): A11, A12, A22, B1, B2
    into ``system``.

    Each term's rows ``(a, b, c, r)`` share the weight ``psi'`` of the sum of their squared residuals
    ``a U + b V + c`` (``r``, when (U, V) is still the point ``at_linearisation``), and add
    ``w a a, w a b, w b b, w a c, w b c`` to the system. cv2's accumulate functions fuse each product
    with its sum; the first row writes the system instead of adding to it.
    """
    A11, A12, A22, B1, B2 = system
    residual, s2, weighted = scratch("residual"), scratch("squares"), scratch("weighted")
    first = True
    for weight, rows in terms:
        for k, (a, b, c, at_point) in enumerate(rows):
            r = at_point if at_linearisation else _residual(a, b, c, U, V, residual)
            if k == 0:
                np.multiply(r, r, out=s2)
            else:
                cv2.accumulateSquare(r, s2)
        w = charbonnier_weight(s2, epsilon, exponent, out=s2)
        w *= inside
        if weight != 1:
            w *= weight
        for a, b, c, _ in rows:
            add = _write if first else cv2.accumulateProduct
            np.multiply(w, a, out=weighted)
            for other, total in ((a, A11), (b, A12), (c, B1)):
                add(weighted, other, total)
            np.multiply(w, b, out=weighted)
            for other, total in ((b, A22), (c, B2)):
                add(weighted, other, total)
            first = False


def _residual(a, b, c, U, V, out):
    """``a U + b V + c`` into ``out``."""
    np.copyto(out, c)
    cv2.accumulateProduct(a, U, out)
    return cv2.accumulateProduct(b, V, out)


def _write(x, y, out):
    """``out = x y``: the first product, where cv2.accumulateProduct would add it."""
    return np.multiply(x, y, out=out)
