"""Checks for unit 3, Lucas-Kanade: the four functions of the notes' pseudocode.

Each check compares the student's function with the reference in
:mod:`motionlab.flow.lucas_kanade` and recognises the typical mistakes: the notes'
even, off-centre window and its x-for-row slice, (U, V) or (x, y) swapped, the sign of
``b``, no guard for a singular AᵀA, gradients of the wrong scale, uint8 arithmetic, the
image border; and calls to the library functions the exercise replaces.
"""

from __future__ import annotations

import importlib

import numpy as np

from ._core import Case, close, compare_arrays, compare_tuple_of_arrays, hint_swapped_pair, run_check

__all__ = ["compute_gradients", "extract_local_region", "solve_linear_system", "lucas_kanade_optical_flow"]

# The optical-flow functions a from-scratch exercise must not call, and the references themselves.
FORBIDDEN = [
    "cv2.calcOpticalFlowPyrLK",
    "cv2.calcOpticalFlowFarneback",
    "cv2.optflow",
    "skimage.registration",
    "skimage.registration.optical_flow_ilk",
    "skimage.registration.optical_flow_tvl1",
    "skimage.registration.phase_cross_correlation",
    "motionlab.flow.lucas_kanade.compute_gradients",
    "motionlab.flow.lucas_kanade.extract_local_region",
    "motionlab.flow.lucas_kanade.solve_linear_system",
    "motionlab.flow.lucas_kanade.lucas_kanade_optical_flow",
    "motionlab.flow.lucas_kanade.lucas_kanade",
    "motionlab.flow.lucas_kanade.iterative_lucas_kanade",
    "motionlab.flow.lucas_kanade.pyramidal_lucas_kanade",
]


def _ref():
    return importlib.import_module("motionlab.flow.lucas_kanade")


class _Raised:
    """What a student's function raised, kept so that a hint can explain it."""

    def __init__(self, error: Exception):
        self.error = error

    def __str__(self):
        return f"raised {type(self.error).__name__}: {self.error}"


def _catching(func):
    """Call ``func`` and turn an ordinary exception into a :class:`_Raised` value (for hints).

    NotImplementedError and the machinery's own signals (BaseException) pass through.
    """

    def call(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except NotImplementedError:
            raise
        except Exception as error:  # noqa: BLE001 - reported by the comparator
            return _Raised(error)

    return call


def _allowing_raised(compare):
    def wrapped(actual, expected, case):
        if isinstance(actual, _Raised):
            return str(actual)
        return compare(actual, expected, case)

    return wrapped


def _pairclose(actual, expected, atol=1e-6) -> bool:
    return (isinstance(actual, (tuple, list)) and len(actual) == 2
            and close(actual[0], expected[0], atol) and close(actual[1], expected[1], atol))


def _commonclose(actual, target, atol=1e-6, min_share=0.5) -> bool:
    """Whether (U, V) ``actual`` agrees with ``target`` on the pixels where both are finite
    (at least ``min_share`` of the target's finite pixels)."""
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return False
    for a, t in zip(actual, target):
        a, t = np.asarray(a, dtype=np.float64), np.asarray(t, dtype=np.float64)
        if a.shape != t.shape:
            return False
        both = np.isfinite(a) & np.isfinite(t)
        if both.sum() == 0 or both.sum() < min_share * np.isfinite(t).sum():
            return False
        if not np.allclose(a[both], t[both], atol=atol):
            return False
    return True


# --------------------------------------------------------------------------- test images

def _pattern(shape, shift=(0.0, 0.0), seed=0):
    """A smooth, textured image (sum of plane waves, 0..255) moved by ``shift`` = (u, v), exactly."""
    rng = np.random.default_rng(seed)
    ys, xs = np.indices(shape, dtype=np.float64)
    xs, ys = xs - shift[0], ys - shift[1]
    image = np.full(shape, 128.0)
    for _ in range(4):
        kx, ky = rng.uniform(-0.7, 0.7, 2)
        image += 25.0 * np.sin(kx * xs + ky * ys + rng.uniform(0, 2 * np.pi))
    return image


def _edge(shape, position):
    """A vertical step edge at column ``position`` (sub-pixel, smoothed over about two pixels)."""
    xs = np.arange(shape[1], dtype=np.float64)
    row = 60.0 + 120.0 / (1.0 + np.exp(-(xs - position) * 1.5))
    return np.tile(row, (shape[0], 1))


# --------------------------------------------------------------------------- compute_gradients

def _hint_gradient_scale(actual, expected, case):
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    image = np.asarray(case.args[0], dtype=np.float64)
    for name, a, e in zip(("Ix", "Iy"), actual, expected):
        a = np.asarray(a, dtype=np.float64)
        if a.shape != e.shape:
            return None
        inner = (slice(1, -1), slice(1, -1))
        mask = np.abs(e[inner]) > 1e-9
        if not mask.any():
            continue
        ratio = float(np.median(a[inner][mask] / e[inner][mask]))
        if abs(ratio - 1) > 1e-3 and np.allclose(a[inner], ratio * e[inner], atol=1e-6):
            extra = " You forgot the 1/2 of the central difference." if abs(ratio - 2) < 1e-3 else ""
            return (f"{name} is the expected gradient times {ratio:.4g}: the gradient has the wrong scale. "
                    f"Use central differences (I[x+1] - I[x-1]) / 2, in grey levels per pixel.{extra} "
                    "The scale matters: a gradient twice too large halves the flow.")
    if all(close(np.asarray(a)[1:-1, 1:-1], e[1:-1, 1:-1]) for a, e in zip(actual, expected)):
        return None  # the interior is right: not a different operator
    sobel = _sobel(image)
    for factor in (1.0, 1 / 8):
        if all(close(np.asarray(a)[1:-1, 1:-1], factor * s[1:-1, 1:-1]) for a, s in zip(actual, sobel)):
            scale = "" if factor == 1 else " divided by 8"
            return (f"you computed Sobel{scale}: that smooths across the derivative. This exercise's gradient "
                    "is the plain central difference (I[x+1] - I[x-1]) / 2.")
    return None


def _sobel(image):
    from scipy import ndimage

    return (ndimage.correlate(image, np.array([[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]], float), mode="nearest"),
            ndimage.correlate(image, np.array([[-1, -2, -1], [0, 0, 0], [1, 2, 1]], float), mode="nearest"))


def _hint_forward_difference(actual, expected, case):
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    image = np.asarray(case.args[0], dtype=np.float64)
    fx, fy = np.zeros_like(image), np.zeros_like(image)
    fx[:, :-1] = image[:, 1:] - image[:, :-1]
    fy[:-1, :] = image[1:, :] - image[:-1, :]
    a = [np.asarray(v, dtype=np.float64) for v in actual]
    if a[0].shape == image.shape and close(a[0][:, :-1], fx[:, :-1]) and not close(a[0], expected[0]):
        return ("you took forward differences I[x+1] - I[x]: they are centred half a pixel to the right. "
                "Use central differences (I[x+1] - I[x-1]) / 2.")
    return None


def _hint_uint8(actual, expected, case):
    image = case.args[0]
    if isinstance(image, np.ndarray) and image.dtype == np.uint8 and isinstance(actual, (tuple, list)):
        if any(isinstance(a, np.ndarray) and a.dtype.kind in "ui" for a in actual) or not _pairclose(actual, expected):
            return ("with uint8 images, I[x+1] - I[x-1] wraps around (5 - 10 = 251): convert to float64 first "
                    "(image.astype(np.float64)).")
    return None


def _hint_gradient_border(actual, expected, case):
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    a = [np.asarray(v, dtype=np.float64) for v in actual]
    if any(v.shape != e.shape or min(e.shape) < 3 for v, e in zip(a, expected)):
        return None
    if all(close(v[1:-1, 1:-1], e[1:-1, 1:-1]) for v, e in zip(a, expected)):
        return ("the interior is right but the first/last column or row is not: there, use one-sided "
                "differences (I[1] - I[0] and I[-1] - I[-2]), as np.gradient does; np.roll would wrap "
                "around to the other side of the image.")
    return None


def _hint_gradients_transposed(actual, expected, case):
    if isinstance(actual, (tuple, list)) and len(actual) == 2:
        a = [np.asarray(v, dtype=np.float64) for v in actual]
        if all(v.shape == e.T.shape for v, e in zip(a, expected)) and a[0].shape != expected[0].shape:
            return "your arrays are transposed: an image is indexed image[y, x], rows first."
    return None


def compute_gradients(student):
    """Check ``compute_gradients(image) -> (Ix, Iy)``: central differences, float64, one-sided at the border."""
    rng = np.random.default_rng(3)
    xs = np.tile(np.arange(6, dtype=np.float64), (4, 1))
    cases = [
        Case("a smooth pattern 7x9", (_pattern((7, 9), seed=1),)),
        Case("a horizontal ramp I = x, 4x6 (Ix = 1, Iy = 0)", (xs,)),
        Case("a vertical ramp I = 3y, 5x4 (Ix = 0, Iy = 3)", (3.0 * np.arange(5.0)[:, None] * np.ones((1, 4)),)),
        Case("random 6x5 float", (rng.normal(100, 30, (6, 5)),)),
        Case("a decreasing uint8 ramp 3x5 (uint8 would wrap around)", (np.tile(np.array([200, 150, 100, 50, 0], np.uint8), (3, 1)),)),
        Case("random uint8 5x7", (rng.integers(0, 256, (5, 7), dtype=np.uint8),)),
        Case("a 2x2 image (one-sided differences only)", (np.array([[1.0, 4.0], [9.0, 2.0]]),)),
    ]
    return run_check("compute_gradients", student, _ref().compute_gradients, cases,
                     compare=compare_tuple_of_arrays(("Ix", "Iy"), atol=1e-9),
                     hints=[_hint_gradients_transposed, hint_swapped_pair, _hint_uint8, _hint_gradient_scale,
                            _hint_forward_difference, _hint_gradient_border],
                     forbidden=FORBIDDEN)


# --------------------------------------------------------------------------- extract_local_region

def _region(image, top, bottom, left, right):
    return image[max(0, top):max(0, bottom), max(0, left):max(0, right)]


def _hint_region(actual, expected, case):
    if not isinstance(actual, np.ndarray):
        return None
    image, x, y, w = case.args
    h = w // 2
    if close(actual, _region(image, x - h, x + h, y - h, y + h)) or close(actual, image[x - h:x + h, y - h:y + h]):
        return ("this is the notes' slice as written, image[x - w//2 : x + w//2, y - w//2 : y + w//2], with two "
                "mistakes: x and y are swapped (the first index of an image is the row, y) and the window is even "
                "(a slice excludes its end, so it has w - 1 pixels and cannot be centred). Write "
                "image[y - h : y + h + 1, x - h : x + h + 1] with h = window_size // 2.")
    if close(actual, _region(image, y - h, y + h, x - h, x + h)) or close(actual, image[y - h:y + h, x - h:x + h]):
        return ("this is the notes' slice [y - w//2 : y + w//2]: it has w - 1 pixels (an even window), so it "
                "cannot be centred. The end of a slice is excluded: end at y + w//2 + 1.")
    if close(actual, _region(image, x - h, x + h + 1, y - h, y + h + 1)) or close(actual, _region(image, x - h, x + h, y - h, y + h)):
        return ("x and y are swapped: the first index of an image is the row (y), the second the column (x); "
                "write image[y - h : y + h + 1, x - h : x + h + 1].")
    if close(actual, _region(image, y, y + w, x, x + w)) or close(actual, _region(image, y - w, y, x - w, x)):
        return "the window is off-centre: it must run from y - h to y + h (h = window_size // 2), around the pixel."
    if actual.size == 0 or (actual.shape != expected.shape and (y - h < 0 or x - h < 0)):
        return ("at the border y - h (or x - h) is negative, and NumPy counts a negative start from the end of "
                "the array. Clip it: image[max(0, y - h) : y + h + 1, max(0, x - h) : x + h + 1].")
    return None


def extract_local_region(student):
    """Check ``extract_local_region(image, x, y, window_size)``: odd, centred, row first, clipped at the border."""
    image = np.arange(6 * 8, dtype=np.float64).reshape(6, 8)  # unique values: a wrong window is recognisable
    tall = np.arange(9 * 7, dtype=np.float64).reshape(9, 7) * 0.5
    cases = [
        Case("3x3 window at x=3, y=2 of a 6x8 image", (image, 3, 2, 3)),
        Case("5x5 window at x=4, y=2 of a 6x8 image", (image, 4, 2, 5)),
        Case("5x5 window at x=2, y=5 of a 9x7 image (x and y differ)", (tall, 2, 5, 5)),
        Case("1x1 window (the pixel itself)", (image, 6, 1, 1)),
        Case("3x3 window at the top-left corner (clipped)", (image, 0, 0, 3)),
        Case("5x5 window at x=1, y=4 near the left border (clipped)", (tall, 1, 4, 5)),
        Case("3x3 window at the bottom-right corner (clipped)", (image, 7, 5, 3)),
    ]
    return run_check("extract_local_region", student, _ref().extract_local_region, cases,
                     compare=compare_arrays(), hints=[_hint_region], forbidden=FORBIDDEN)


# --------------------------------------------------------------------------- solve_linear_system

def _hint_linalg_error(actual, expected, case):
    if isinstance(actual, _Raised) and isinstance(actual.error, np.linalg.LinAlgError):
        return ("AᵀA is singular here (a flat patch or a straight edge), so it cannot be inverted. Guard it: "
                "if the smaller eigenvalue of AᵀA / n (np.linalg.eigvalsh) is below min_eigenvalue, "
                "return np.array([np.nan, np.nan]).")
    return None


def _hint_no_guard(actual, expected, case):
    if not isinstance(actual, np.ndarray) or actual.shape != (2,) or not np.all(np.isnan(expected)):
        return None
    if np.all(np.isnan(actual)):
        return None
    A = np.asarray(case.args[0], dtype=np.float64)
    threshold = case.kwargs.get("min_eigenvalue", case.args[2] if len(case.args) > 2 else _ref().DEFAULT_MIN_EIGENVALUE)
    smallest_sum = np.linalg.eigvalsh(A.T @ A)[0]
    smallest_mean = np.linalg.eigvalsh(A.T @ A / len(A))[0]
    if smallest_sum >= threshold:
        return (f"your guard let this system through, but the smaller eigenvalue of AᵀA / n is {smallest_mean:.3g}, "
                f"below min_eigenvalue = {threshold:g}. Test exactly that number: the smaller eigenvalue of "
                "AᵀA / n, the mean over the window, so that it does not depend on the window size "
                f"(np.linalg.eigvalsh(AᵀA / n)[0]). Not AᵀA's own (here {smallest_sum:.3g}, it passes), and not the determinant or "
                "the trace, which are not the smaller eigenvalue.")
    return ("no guard for a singular AᵀA: here its smaller eigenvalue is below min_eigenvalue (a flat or nearly "
            "flat patch, or a straight edge) and the flow is undetermined. Return np.array([np.nan, np.nan]); "
            "a pseudo-inverse would silently return 0 or the normal flow.")


def _hint_solution_sign(actual, expected, case):
    if isinstance(actual, np.ndarray) and close(-actual, expected) and not close(actual, expected):
        return "your solution has the opposite sign: solve AᵀA d = Aᵀb with b as given (b already holds -It)."
    return None


def _hint_solution_swapped(actual, expected, case):
    if isinstance(actual, np.ndarray) and actual.shape == (2,) and close(actual[::-1], expected) and not close(actual, expected):
        return "u and v are swapped: the first column of A is Ix (along x), so the first unknown is u."
    return None


def solve_linear_system(student):
    """Check ``solve_linear_system(A, b, min_eigenvalue)``: least squares, [nan, nan] when AᵀA/n is near singular."""
    rng = np.random.default_rng(5)
    A_good = rng.normal(0, 10, (9, 2))
    b_good = A_good @ np.array([0.3, -0.7]) + rng.normal(0, 0.5, 9)
    A_exact = rng.normal(0, 20, (25, 2))
    A_edge = np.column_stack([rng.normal(0, 15, 25), np.zeros(25)])
    A_tiny = rng.normal(0, 0.2, (225, 2))
    A_corr = rng.normal(0, 10, (49, 1)) @ np.array([[1.0, 0.9]]) + rng.normal(0, 3, (49, 2))
    cases = [
        Case("a well-conditioned 9x2 system with noise", (A_good, b_good)),
        Case("an exact 25x2 system with (u, v) = (1.5, -2)", (A_exact, A_exact @ np.array([1.5, -2.0]))),
        Case("a flat patch (A = 0, b = 0)", (np.zeros((9, 2)), np.zeros(9))),
        Case("a straight edge (Iy = 0 everywhere)", (A_edge, A_edge @ np.array([0.4, 0.0]))),
        Case("a nearly flat 15x15 patch (tiny gradients)", (A_tiny, rng.normal(0, 0.2, 225))),
        Case("correlated gradients, 7x7 window", (A_corr, A_corr @ np.array([-0.2, 0.6]) + rng.normal(0, 1, 49))),
        Case("the same with min_eigenvalue=100 (now unreliable)", (A_corr, A_corr @ np.array([-0.2, 0.6])), {"min_eigenvalue": 100.0}),
        Case("integer A and b", (np.array([[2, 0], [0, 3], [1, 1], [4, -2]]), np.array([1, -3, 2, 5])), {"min_eigenvalue": 0.5}),
    ]
    return run_check("solve_linear_system", _catching(student) if callable(student) else student,
                     _ref().solve_linear_system, cases,
                     compare=_allowing_raised(compare_arrays(atol=1e-9, rtol=1e-9)),
                     hints=[_hint_linalg_error, _hint_no_guard, _hint_solution_sign, _hint_solution_swapped],
                     forbidden=FORBIDDEN)


# --------------------------------------------------------------------------- lucas_kanade_optical_flow

def _loop_variant(I1, I2, window_size, *, start=None, stop=None, scale=1.0, sign=1.0, guard=True,
                  normal_equations=False):
    """The loop with one deliberate mistake, to recognise it in a student's result."""
    ref = _ref()
    I1 = np.asarray(I1, dtype=np.float64)
    I2 = np.asarray(I2, dtype=np.float64)
    h = window_size // 2
    start = -h if start is None else start
    stop = h + 1 if stop is None else stop
    Ix, Iy = ref.compute_gradients(I1)
    Ix, Iy = Ix * scale, Iy * scale
    It = I2 - I1
    U = np.full(I1.shape, np.nan)
    V = np.full(I1.shape, np.nan)
    for y in range(h, I1.shape[0] - h):
        for x in range(h, I1.shape[1] - h):
            rows = slice(max(0, y + start), y + stop)
            cols = slice(max(0, x + start), x + stop)
            A = np.column_stack([Ix[rows, cols].ravel(), Iy[rows, cols].ravel()])
            b = -sign * It[rows, cols].ravel()
            if A.shape[0] < 2:
                continue
            if normal_equations:  # the notes' call: solve_linear_system(A.T @ A, A.T @ b)
                U[y, x], V[y, x] = ref.solve_linear_system(A.T @ A, A.T @ b)
            elif guard:
                U[y, x], V[y, x] = ref.solve_linear_system(A, b)
            else:
                U[y, x], V[y, x] = np.linalg.pinv(A) @ b
    return U, V


def _hint_flow_index_error(actual, expected, case):
    if isinstance(actual, _Raised) and isinstance(actual.error, IndexError):
        return ("an index is out of range, probably U[x, y]: the pseudocode writes U[x, y], but arrays are "
                "indexed [row, col], so the pixel at column x, row y is U[y, x].")
    return None


def _hint_flow_transposed(actual, expected, case):
    if isinstance(actual, (tuple, list)) and len(actual) == 2:
        a = [np.asarray(v, dtype=np.float64) for v in actual]
        if all(v.shape == e.shape for v, e in zip(a, expected)) and close(a[0].T, expected[0]) and close(a[1].T, expected[1]):
            return ("your U and V are transposed (x and y swapped): the pseudocode's U[x, y] must be U[y, x] "
                    "(row first), and the window around column x, row y is image[y-h:y+h+1, x-h:x+h+1].")
        if any(v.shape == e.T.shape and v.shape != e.shape for v, e in zip(a, expected)):
            return "your arrays have the transposed shape: U and V are indexed [row, col], like the image."
        if all(v.shape == e.shape for v, e in zip(a, expected)):
            m = min(expected[0].shape)
            corner = [v[:m, :m] for v in a]
            if _commonclose(corner, [e[:m, :m].T for e in expected]) and not _commonclose(corner, [e[:m, :m] for e in expected]):
                return ("your flow at (row y, column x) is the expected flow at (row x, column y): x and y are "
                        "swapped, in the window or in U[x, y]. The window around column x, row y is "
                        "image[y-h : y+h+1, x-h : x+h+1] and the result goes to U[y, x].")
    return None


def _hint_flow_uint8(actual, expected, case):
    I1 = case.args[0]
    if isinstance(I1, np.ndarray) and I1.dtype == np.uint8 and not _pairclose(actual, expected):
        return ("the frames are uint8: I2 - I1 wraps around (3 - 5 = 254). Convert both to float64 before "
                "computing gradients and It.")
    return None


def _hint_flow_sign(actual, expected, case):
    if isinstance(actual, (tuple, list)) and len(actual) == 2:
        negated = (-np.asarray(actual[0], dtype=np.float64), -np.asarray(actual[1], dtype=np.float64))
        if _pairclose(negated, expected) and not _pairclose(actual, expected):
            return ("the flow has the opposite sign: the constraint is Ix u + Iy v = -It with It = I2 - I1, "
                    "so b = -It (not +It, and not I1 - I2 negated again).")
    return None


def _hint_flow_scale(actual, expected, case):
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    a, e = np.asarray(actual[0], dtype=np.float64), np.asarray(expected[0], dtype=np.float64)
    if a.shape != e.shape:
        return None
    both = np.isfinite(a) & np.isfinite(e) & (np.abs(e) > 1e-6)
    if both.sum() < 3:
        return None
    ratio = float(np.median(a[both] / e[both]))
    if abs(ratio - 1) > 1e-3 and np.allclose(a[both], ratio * e[both], rtol=1e-6, atol=1e-9):
        return (f"your flow is the expected one times {ratio:.4g}: the gradients have the wrong scale "
                f"(a gradient k times too large gives a flow k times too small). compute_gradients must "
                f"return central differences (I[x+1] - I[x-1]) / 2.")
    return None


def _hint_flow_window(actual, expected, case):
    I1, I2, w = case.args[:3]
    h = w // 2
    if _commonclose(actual, _loop_variant(I1, I2, w, start=-h, stop=h)):
        return ("your window is the notes' even one, [y - w//2 : y + w//2], which has w - 1 pixels and is not "
                "centred: extract_local_region must return image[y-h : y+h+1, x-h : x+h+1].")
    if _commonclose(actual, _loop_variant(I1, I2, w, start=0, stop=w)):
        return "your window is off-centre (it starts at the pixel): it must run from y - h to y + h around it."
    return None


def _hint_flow_guard(actual, expected, case):
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    a = np.asarray(actual[0], dtype=np.float64)
    e = np.asarray(expected[0], dtype=np.float64)
    if a.shape != e.shape:
        return None
    w = case.args[2]
    h = w // 2
    inner = np.zeros(e.shape, dtype=bool)
    inner[h:e.shape[0] - h, h:e.shape[1] - h] = True
    border = ~inner
    if np.any(np.isfinite(a[border])) and not np.any(np.isnan(a[border])):
        zeros = np.all(a[border] == 0)
        why = " (the pseudocode's zeros_like leaves 0 there, which claims 'no motion')" if zeros else ""
        return ("at the border the window does not fit inside the image and the flow is unknown: leave NaN "
                f"there{why}. Start from np.full(I1.shape, np.nan) and loop over rows h .. H-h-1 and "
                "columns h .. W-h-1 (h = window_size // 2).")
    if np.any(np.isfinite(a[inner]) & np.isnan(e[inner])):
        return ("where AᵀA is (nearly) singular, a flat patch or a straight edge, the expected flow is NaN but "
                "yours is a number: solve_linear_system must guard with the smaller eigenvalue of AᵀA / n "
                "(Shi-Tomasi) and return NaN.")
    return None


def _hint_flow_normal_equations(actual, expected, case):
    if _commonclose(actual, expected) and _pairclose(actual, _loop_variant(*case.args[:3], normal_equations=True)):
        return ("you called solve_linear_system(A.T @ A, A.T @ b), as the notes do. Our solve_linear_system takes "
                "the window's A (n, 2) and b (n,) themselves and forms the normal equations inside, so that it "
                "can test the smaller eigenvalue of AᵀA / n; given AᵀA it tests the wrong matrix and lets "
                "low-contrast windows through. Call solve_linear_system(A, b).")
    return None


def _hint_flow_all_nan(actual, expected, case):
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    a, e = np.asarray(actual[0], dtype=np.float64), np.asarray(expected[0], dtype=np.float64)
    if a.shape == e.shape and np.all(np.isnan(a)) and np.any(np.isfinite(e)):
        return ("your flow is NaN at every pixel: solve_linear_system found every window unreliable. Check the "
                "shape of A: it must be (n, 2), one row [Ix, Iy] per pixel of the window. The notes' "
                "concatenate(Ix_local, Iy_local, axis=1) of two w x w windows is a w x 2w image, not the system: "
                "flatten each window and stack them as columns, np.column_stack([Ix_local.ravel(), "
                "Iy_local.ravel()]), with b = -It_local.ravel().")
    return None


def lucas_kanade_optical_flow(student):
    """Check ``lucas_kanade_optical_flow(I1, I2, window_size) -> (U, V)`` on small synthetic pairs."""
    textured = _pattern((18, 22), seed=2)
    flat_right = textured.copy()
    flat_right[:, 11:] = 128.0
    flat_right_moved = _pattern((18, 22), (0.3, 0.2), seed=2)
    flat_right_moved[:, 11:] = 128.0
    # a faint copy of the texture on the right: gradients of about a grey level, below the threshold of 1
    low_right = textured.copy()
    low_right[:, 11:] = 128.0 + 0.04 * (textured[:, 11:] - 128.0)
    low_right_moved = _pattern((18, 22), (0.3, 0.2), seed=2)
    low_right_moved[:, 11:] = 128.0 + 0.04 * (low_right_moved[:, 11:] - 128.0)
    cases = [
        Case("a smooth pattern moved by (0.3, -0.2), 16x20, window 5",
             (_pattern((16, 20), seed=0), _pattern((16, 20), (0.3, -0.2), seed=0), 5)),
        Case("a square 15x15 pattern moved by (0.5, 0.1), window 5",
             (_pattern((15, 15), seed=4), _pattern((15, 15), (0.5, 0.1), seed=4), 5)),
        Case("a non-square 13x21 pattern moved by (-0.25, 0.4), window 7",
             (_pattern((13, 21), seed=1), _pattern((13, 21), (-0.25, 0.4), seed=1), 7)),
        Case("no motion (I2 = I1), window 3", (_pattern((9, 11), seed=3), _pattern((9, 11), seed=3), 3)),
        Case("textured left half, flat right half (NaN where flat), window 5", (flat_right, flat_right_moved, 5)),
        Case("textured left half, low-contrast right half (NaN where AᵀA / n is small), window 5",
             (low_right, low_right_moved, 5)),
        Case("a straight edge moving right by 0.4 (the aperture problem), window 5",
             (_edge((12, 16), 7.0), _edge((12, 16), 7.4), 5)),
        Case("uint8 frames moved by (0.4, 0.3), window 5",
             (np.rint(_pattern((14, 17), seed=5)).astype(np.uint8),
              np.rint(_pattern((14, 17), (0.4, 0.3), seed=5)).astype(np.uint8), 5)),
    ]
    return run_check("lucas_kanade_optical_flow", _catching(student) if callable(student) else student,
                     _ref().lucas_kanade_optical_flow, cases,
                     compare=_allowing_raised(compare_tuple_of_arrays(("U", "V"), atol=1e-6)),
                     hints=[_hint_flow_index_error, _hint_linalg_error, _hint_flow_transposed, hint_swapped_pair, _hint_flow_sign,
                            _hint_flow_uint8, _hint_flow_scale, _hint_flow_window, _hint_flow_all_nan, _hint_flow_normal_equations, _hint_flow_guard],
                     forbidden=FORBIDDEN, timeout=20.0)
