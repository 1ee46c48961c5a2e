"""The unit-2 checks both ways: correct implementations written here pass; typical mistakes are
rejected with the hint that names them."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest
import scipy.ndimage as ndi

from motionlab import checks

sliding = np.lib.stride_tricks.sliding_window_view
SOBEL_X = np.array([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]])
PREWITT_X = np.array([[-1.0, 0.0, 1.0]] * 3)


# --------------------------------------------------------------------------- correct implementations

def good_correlate2d(image, kernel):
    image, kernel = np.asarray(image, dtype=np.float64), np.asarray(kernel, dtype=np.float64)
    kh, kw = kernel.shape
    padded = np.pad(image, ((kh // 2, kh // 2), (kw // 2, kw // 2)), mode="reflect")
    return np.einsum("yxij,ij->yx", sliding(padded, (kh, kw)), kernel)


def loop_correlate2d(image, kernel):
    """The teaching version: a loop over pixels, slow but right."""
    image = image.astype(np.float64)
    kh, kw = kernel.shape
    padded = np.pad(image, ((kh // 2, kh // 2), (kw // 2, kw // 2)), mode="reflect")
    out = np.zeros(image.shape)
    for y in range(image.shape[0]):
        for x in range(image.shape[1]):
            out[y, x] = np.sum(padded[y:y + kh, x:x + kw] * kernel)
    return out


def good_sobel(image):
    return good_correlate2d(image, SOBEL_X), good_correlate2d(image, SOBEL_X.T)


def sliced_sobel(image):
    p = np.pad(image.astype(np.float64), 1, mode="reflect")
    smooth_y = p[:-2] + 2 * p[1:-1] + p[2:]
    smooth_x = p[:, :-2] + 2 * p[:, 1:-1] + p[:, 2:]
    return smooth_y[:, 2:] - smooth_y[:, :-2], smooth_x[2:] - smooth_x[:-2]


def good_prewitt(image):
    return good_correlate2d(image, PREWITT_X), good_correlate2d(image, PREWITT_X.T)


def good_magnitude(gx, gy):
    return np.sqrt(gx.astype(np.float64) ** 2 + gy.astype(np.float64) ** 2)


def good_orientation(gx, gy):
    return np.arctan2(gy.astype(np.float64), gx.astype(np.float64))


def orientation_0_to_2pi(gx, gy):
    return np.mod(good_orientation(gx, gy), 2 * np.pi)


@pytest.mark.parametrize("name,student", [
    ("correlate2d", good_correlate2d), ("correlate2d", loop_correlate2d),
    ("sobel_gradients", good_sobel), ("sobel_gradients", sliced_sobel),
    ("prewitt_gradients", good_prewitt),
    ("gradient_magnitude", good_magnitude), ("gradient_magnitude", lambda gx, gy: np.hypot(gx.astype(np.float64), gy.astype(np.float64))),
    ("gradient_orientation", good_orientation), ("gradient_orientation", orientation_0_to_2pi),
])
def test_correct_implementations_pass(name, student, capsys):
    assert getattr(checks, name)(student) is None  # a check cell shows only the printed line
    out = capsys.readouterr().out.strip()
    assert re.fullmatch(rf"{name}: \d+ cases passed", out) and int(out.split()[1]) >= 4, out


# --------------------------------------------------------------------------- correlate2d mistakes

def convolving(image, kernel):
    return good_correlate2d(image, np.asarray(kernel)[::-1, ::-1])


def padding(mode):
    def correlate(image, kernel):
        kh, kw = kernel.shape
        padded = np.pad(image.astype(np.float64), ((kh // 2, kh // 2), (kw // 2, kw // 2)), mode=mode)
        return np.einsum("yxij,ij->yx", sliding(padded, (kh, kw)), kernel)
    return correlate


def valid_only(image, kernel):
    return np.einsum("yxij,ij->yx", sliding(image.astype(np.float64), kernel.shape), kernel)


def kernel_transposed(image, kernel):
    return good_correlate2d(image, kernel.T)


def stored_in_uint8(image, kernel):
    """np.zeros_like(image) keeps uint8: every sum wraps when it is stored."""
    out = np.zeros_like(image)
    with np.errstate(invalid="ignore"):
        out[...] = good_correlate2d(image, kernel)
    return out


def one_sided_padding(image, kernel):
    kh, kw = kernel.shape
    padded = np.pad(image.astype(np.float64), ((0, kh - 1), (0, kw - 1)), mode="reflect")
    return np.einsum("yxij,ij->yx", sliding(padded, (kh, kw)), kernel)


def float32_result(image, kernel):
    return good_correlate2d(image, kernel).astype(np.float32)


def uses_filter2D(image, kernel):
    return cv2.filter2D(image.astype(np.float64), cv2.CV_64F, kernel, borderType=cv2.BORDER_REFLECT_101)


def uses_ndimage(image, kernel):
    return ndi.correlate(image.astype(np.float64), kernel, mode="mirror")


def uses_scipy_signal(image, kernel):
    import scipy.signal
    return scipy.signal.correlate2d(image.astype(np.float64), kernel, mode="same", boundary="symm")


def uses_reference(image, kernel):
    from motionlab.filters import correlate2d
    return correlate2d(image, kernel)


@pytest.mark.parametrize("student,hint", [
    (convolving, "that is convolution, not correlation"),
    (padding("constant"), "you padded with zeros"),
    (padding("symmetric"), "mode='symmetric'"),
    (padding("edge"), "repeats the edge pixel"),
    (valid_only, "'valid' part"),
    (kernel_transposed, "kernel transposed"),
    (stored_in_uint8, "wraps around"),
    (one_sided_padding, "shifted by"),
    (float32_result, "return float64"),
    (uses_filter2D, "calls cv2.filter2D"),
    (uses_ndimage, "calls scipy.ndimage"),
    (uses_scipy_signal, "calls scipy.signal"),
    (uses_reference, "calls motionlab.filters"),
])
def test_correlate2d_mistakes_are_named(student, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.correlate2d(student)


# --------------------------------------------------------------------------- sobel / prewitt mistakes

def sobel_swapped(image):
    gx, gy = good_sobel(image)
    return gy, gx


def sobel_transposed_kernels(image):
    return good_correlate2d(image, SOBEL_X.T), good_correlate2d(image, SOBEL_X)


def sobel_convolved(image):
    return convolving(image, SOBEL_X), convolving(image, SOBEL_X.T)


def sobel_y_up(image):
    gx, gy = good_sobel(image)
    return gx, -gy


def sobel_zero_padded(image):
    return padding("constant")(image, SOBEL_X), padding("constant")(image, SOBEL_X.T)


def sobel_valid(image):
    return valid_only(image, SOBEL_X), valid_only(image, SOBEL_X.T)


def sobel_in_uint8(image):
    """Slicing a uint8 image: 2 * p and the subtraction wrap modulo 256."""
    p = np.pad(image, 1, mode="reflect")
    smooth_y = p[:-2] + 2 * p[1:-1] + p[2:]
    smooth_x = p[:, :-2] + 2 * p[:, 1:-1] + p[:, 2:]
    return ((smooth_y[:, 2:] - smooth_y[:, :-2]).astype(np.float64),
            (smooth_x[2:] - smooth_x[:-2]).astype(np.float64))


def sobel_normalised(image):
    gx, gy = good_sobel(image)
    return gx / 8, gy / 8


def sobel_central_only(image):
    d = np.array([[-1.0, 0.0, 1.0]])
    return good_correlate2d(image, d), good_correlate2d(image, d.T)


def sobel_float32(image):
    gx, gy = good_sobel(image)
    return gx.astype(np.float32), gy.astype(np.float32)


def sobel_cv2(image):
    return cv2.Sobel(image, cv2.CV_64F, 1, 0, ksize=3), cv2.Sobel(image, cv2.CV_64F, 0, 1, ksize=3)


def sobel_scipy(image):
    image = image.astype(np.float64)
    return ndi.sobel(image, axis=1, mode="mirror"), ndi.sobel(image, axis=0, mode="mirror")


def sobel_skimage(image):
    import skimage.filters
    image = image.astype(np.float64)
    return 4 * skimage.filters.sobel(image, axis=1, mode="mirror"), 4 * skimage.filters.sobel(image, axis=0, mode="mirror")


def sobel_via_filter2D(image):
    return uses_filter2D(image, SOBEL_X), uses_filter2D(image, SOBEL_X.T)


@pytest.mark.parametrize("student,hint", [
    (sobel_swapped, "gx and gy are swapped"),
    (sobel_transposed_kernels, "each kernel is transposed"),
    (sobel_convolved, "you convolved"),
    (sobel_y_up, "gy has the opposite sign"),
    (sobel_zero_padded, "you padded with zeros"),
    (sobel_valid, "'valid' part"),
    (sobel_in_uint8, "(wraps around|modulo 256)"),
    (sobel_normalised, "times 0.125"),
    (good_prewitt, "Prewitt weights"),
    (sobel_central_only, "central difference"),
    (lambda image: tuple(np.gradient(np.asarray(image, dtype=np.float64))[::-1]), "that is np.gradient"),
    (sobel_float32, "return float64"),
    (sobel_cv2, "calls cv2.Sobel"),
    (sobel_scipy, "calls scipy.ndimage"),
    (sobel_via_filter2D, "calls cv2.filter2D"),
    (sobel_skimage, "calls skimage.filters.sobel"),
])
def test_sobel_mistakes_are_named(student, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.sobel_gradients(student)


def prewitt_swapped(image):
    gx, gy = good_prewitt(image)
    return gy, gx


def prewitt_zero_padded(image):
    return padding("constant")(image, PREWITT_X), padding("constant")(image, PREWITT_X.T)


def prewitt_reflect(image):
    return padding("symmetric")(image, PREWITT_X), padding("symmetric")(image, PREWITT_X.T)


def prewitt_scipy(image):
    image = image.astype(np.float64)
    return ndi.prewitt(image, axis=1, mode="mirror"), ndi.prewitt(image, axis=0, mode="mirror")


def prewitt_normalised(image):
    gx, gy = good_prewitt(image)
    return gx / 6, gy / 6


@pytest.mark.parametrize("student,hint", [
    (good_sobel, "Sobel weights"),
    (prewitt_swapped, "gx and gy are swapped"),
    (prewitt_zero_padded, "you padded with zeros"),
    (prewitt_reflect, "mode='symmetric'"),
    (prewitt_normalised, r"times 0\.1667"),
    (prewitt_scipy, "calls scipy.ndimage"),
])
def test_prewitt_mistakes_are_named(student, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.prewitt_gradients(student)


# --------------------------------------------------------------------------- magnitude and orientation mistakes

def squares_in_int16(gx, gy):
    with np.errstate(invalid="ignore"):
        return np.sqrt(gx ** 2 + gy ** 2).astype(np.float64)  # int16 ** 2 wraps; sqrt of a negative is NaN


@pytest.mark.parametrize("student,hint", [
    (lambda gx, gy: np.abs(gx.astype(float)) + np.abs(gy.astype(float)), r"\|gx\| \+ \|gy\|"),
    (lambda gx, gy: gx.astype(float) ** 2 + gy.astype(float) ** 2, "take the square root"),
    (lambda gx, gy: np.maximum(np.abs(gx), np.abs(gy)).astype(float), r"max\(\|gx\|, \|gy\|\)"),
    (squares_in_int16, "overflows"),
    (lambda gx, gy: (good_magnitude(gx, gy), good_orientation(gx, gy)), "return only the magnitude"),
    (lambda gx, gy: np.hypot(gx, gy).astype(np.float64), "float32 precision"),
    (lambda gx, gy: np.hypot(gx, gy), "float32 precision"),  # right values in float32: no overflow hint
    (lambda gx, gy: cv2.magnitude(gx.astype(np.float64), gy.astype(np.float64)), "calls cv2.magnitude"),
])
def test_gradient_magnitude_mistakes_are_named(student, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.gradient_magnitude(student)


def arctan_ratio(gx, gy):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.arctan(gy.astype(np.float64) / gx.astype(np.float64))


@pytest.mark.parametrize("student,hint", [
    (arctan_ratio, r"np\.arctan2\(gy, gx\)"),
    (lambda gx, gy: np.arctan2(gx.astype(float), gy.astype(float)), "arguments of np.arctan2 are swapped"),
    (lambda gx, gy: np.degrees(good_orientation(gx, gy)), "those are degrees"),
    (lambda gx, gy: -good_orientation(gx, gy), "opposite sign"),
    (lambda gx, gy: good_orientation(gx, gy) + np.pi / 2, "edge direction"),
    (lambda gx, gy: cv2.phase(gx.astype(np.float64), gy.astype(np.float64)), "calls cv2.phase"),
])
def test_gradient_orientation_mistakes_are_named(student, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.gradient_orientation(student)


# --------------------------------------------------------------------------- shared behaviour

@pytest.mark.parametrize("name", ["correlate2d", "sobel_gradients", "prewitt_gradients", "gradient_magnitude",
                                  "gradient_orientation"])
def test_unfinished_exercise_says_not_implemented(name):
    def unfinished(*args):
        raise NotImplementedError()
    with pytest.raises(AssertionError, match="not implemented yet"):
        getattr(checks, name)(unfinished)


def test_modifying_the_input_is_refused():
    def in_place(image):
        image -= image
        return good_sobel(image)
    with pytest.raises(AssertionError, match="modified its argument"):
        checks.sobel_gradients(in_place)
