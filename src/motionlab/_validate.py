"""Argument validation shared by the public functions.

Every helper raises ``TypeError`` or ``ValueError`` with a message that names the
argument and says what was expected, so that a bad call never turns into a silent
wrong answer further down.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "as_image",
    "as_gray_uint8",
    "as_float_image",
    "same_shape",
    "check_positive_int",
    "check_odd_int",
    "check_number",
    "check_finite",
    "check_seed",
    "check_size",
]


def _describe(value) -> str:
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    return f"{type(value).__name__}"


def as_image(value, name: str, *, ndim=(2,), dtypes=None, allow_empty: bool = False) -> np.ndarray:
    """Return ``value`` as an ndarray after checking its type, ndim and dtype.

    Parameters
    ----------
    value : array_like
        The argument to check.
    name : str
        The argument's name, used in the error message.
    ndim : tuple of int
        Accepted numbers of dimensions.
    dtypes : tuple of numpy dtypes, optional
        Accepted dtypes. By default any real numeric dtype (bool excluded).
    allow_empty : bool
        Whether a zero-size array is accepted.
    """
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a NumPy array, got {_describe(value)}")
    if value.ndim not in ndim:
        want = " or ".join(f"{n}-D" for n in ndim)
        raise ValueError(f"{name} must be a {want} array, got shape {value.shape}")
    if dtypes is not None:
        if value.dtype not in [np.dtype(d) for d in dtypes]:
            want = ", ".join(str(np.dtype(d)) for d in dtypes)
            raise TypeError(f"{name} must have dtype {want}, got {value.dtype}")
    elif value.dtype == bool or not (np.issubdtype(value.dtype, np.integer) or np.issubdtype(value.dtype, np.floating)):
        raise TypeError(f"{name} must be a real numeric array (integer or float), got dtype {value.dtype}")
    if not allow_empty and value.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {value.shape}")
    return value


def as_gray_uint8(value, name: str) -> np.ndarray:
    """Check that ``value`` is a 2-D uint8 gray image (H, W)."""
    value = as_image(value, name, ndim=(2,), dtypes=(np.uint8,))
    return value


def as_float_image(value, name: str, *, allow_empty: bool = False) -> np.ndarray:
    """Check that ``value`` is a finite 2-D real image (H, W) and return it as float64.

    The one validator of the float-image functions (flow, filters): a uint8 frame becomes float64
    in 0..255, so differences cannot wrap around. A copy only when the dtype changes.
    """
    if isinstance(value, np.ndarray) and value.ndim == 3:
        raise ValueError(f"{name} must be a 2-D gray image (H, W), got shape {value.shape}; "
                         f"convert a colour frame with cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) first")
    value = check_finite(as_image(value, name, ndim=(2,), allow_empty=allow_empty), name)
    return value.astype(np.float64, copy=False)


def same_shape(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    """Raise ``ValueError`` unless ``a`` and ``b`` have the same shape."""
    if a.shape != b.shape:
        raise ValueError(f"{name_a} and {name_b} must have the same shape, got {a.shape} and {b.shape}")


def check_finite(value: np.ndarray, name: str) -> np.ndarray:
    """Raise ``ValueError`` if a float array holds NaN or infinity."""
    if np.issubdtype(value.dtype, np.floating) and not np.all(np.isfinite(value)):
        raise ValueError(f"{name} must hold finite values only (found NaN or inf)")
    return value


def check_number(value, name: str, *, low=None, high=None, low_inclusive=True, high_inclusive=True) -> float:
    """Check that ``value`` is a real number within the given range and return it as float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if low is not None and (value < low or (value == low and not low_inclusive)):
        op = ">=" if low_inclusive else ">"
        raise ValueError(f"{name} must be {op} {low}, got {value:g}")
    if high is not None and (value > high or (value == high and not high_inclusive)):
        op = "<=" if high_inclusive else "<"
        raise ValueError(f"{name} must be {op} {high}, got {value:g}")
    return value


def check_positive_int(value, name: str, *, minimum: int = 1) -> int:
    """Check that ``value`` is an integer >= ``minimum`` and return it."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_odd_int(value, name: str, *, minimum: int = 1) -> int:
    """Check that ``value`` is an odd integer >= ``minimum`` (window sizes)."""
    value = check_positive_int(value, name, minimum=minimum)
    if value % 2 == 0:
        raise ValueError(f"{name} must be odd so that the window has a centre pixel, got {value}")
    return value


def check_seed(seed, name: str = "seed") -> int:
    """Check that ``seed`` is a non-negative integer (for ``np.random.default_rng``) and return it."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(seed).__name__}")
    if seed < 0:
        raise ValueError(f"{name} must be >= 0, got {seed}")
    return int(seed)


def check_size(size, name: str = "size", *, minimum: int = 1) -> tuple[int, int]:
    """Check that ``size`` is a pair ``(H, W)`` of integers >= ``minimum`` and return it as a tuple."""
    if not isinstance(size, (tuple, list)) or len(size) != 2:
        raise TypeError(f"{name} must be a pair (H, W) of integers, got {size!r}")
    return (check_positive_int(size[0], f"{name}[0] (height)", minimum=minimum),
            check_positive_int(size[1], f"{name}[1] (width)", minimum=minimum))
