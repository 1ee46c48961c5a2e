"""Argument validation: every message names the argument and what was expected."""

import numpy as np
import pytest

from motionlab import _validate as v


def test_as_image_type_ndim_dtype_empty():
    with pytest.raises(TypeError, match="frame must be a NumPy array, got list"):
        v.as_image([1, 2], "frame")
    with pytest.raises(ValueError, match=r"frame must be a 2-D array, got shape \(2, 2, 2\)"):
        v.as_image(np.zeros((2, 2, 2)), "frame")
    with pytest.raises(TypeError, match="frame must have dtype uint8, got float64"):
        v.as_image(np.zeros((2, 2)), "frame", dtypes=(np.uint8,))
    with pytest.raises(TypeError, match="real numeric"):
        v.as_image(np.zeros((2, 2), bool), "frame")
    with pytest.raises(ValueError, match="must not be empty"):
        v.as_image(np.zeros((0, 2)), "frame")
    assert v.as_image(np.zeros((2, 2), np.uint8), "frame", dtypes=(np.uint8,)).shape == (2, 2)


def test_numbers_and_windows():
    with pytest.raises(ValueError, match="window_size must be odd"):
        v.check_odd_int(4, "window_size")
    with pytest.raises(TypeError, match="window_size must be an integer, got float"):
        v.check_odd_int(3.0, "window_size")
    with pytest.raises(ValueError, match="alpha must be > 0"):
        v.check_number(0, "alpha", low=0, low_inclusive=False)
    with pytest.raises(TypeError, match="alpha must be a real number"):
        v.check_number("1", "alpha")
    with pytest.raises(ValueError, match="must be finite"):
        v.check_number(float("nan"), "alpha")
    with pytest.raises(ValueError, match="frame1 and frame2 must have the same shape"):
        v.same_shape(np.zeros((2, 2)), np.zeros((2, 3)), "frame1", "frame2")
    with pytest.raises(ValueError, match="finite"):
        v.check_finite(np.array([np.inf]), "image")


def test_as_float_image_converts_and_names_the_argument():
    frame = np.array([[0, 255]], np.uint8)
    out = v.as_float_image(frame, "frame")
    assert out.dtype == np.float64 and out.tolist() == [[0.0, 255.0]]
    same = np.zeros((2, 2))
    assert v.as_float_image(same, "frame") is same  # no copy when already float64
    with pytest.raises(ValueError, match=r"frame must be a 2-D gray image \(H, W\), got shape \(2, 2, 3\).*cvtColor"):
        v.as_float_image(np.zeros((2, 2, 3)), "frame")
    with pytest.raises(ValueError, match="frame must hold finite values only"):
        v.as_float_image(np.array([[np.nan]]), "frame")
    with pytest.raises(ValueError, match="frame must not be empty"):
        v.as_float_image(np.zeros((0, 2)), "frame")
    assert v.as_float_image(np.zeros((0, 2)), "frame", allow_empty=True).shape == (0, 2)
