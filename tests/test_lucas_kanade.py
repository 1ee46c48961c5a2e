"""motionlab.flow.lucas_kanade against independent truth: NumPy, SciPy, scikit-image's ILK,
OpenCV's pyramid and tracker, and the exact ground truth of the generated sequences."""

from __future__ import annotations

import importlib

import cv2
import numpy as np
import pytest
from scipy import ndimage
from skimage.registration import optical_flow_ilk

from motionlab.data import sequences
from motionlab.flow import angular_error, density, endpoint_error, gaussian_pyramid, warp

lk = importlib.import_module("motionlab.flow.lucas_kanade")


def _pattern(shape, shift=(0.0, 0.0), seed=0):
    rng = np.random.default_rng(seed)
    ys, xs = np.indices(shape, dtype=np.float64)
    xs, ys = xs - shift[0], ys - shift[1]
    image = np.full(shape, 128.0)
    for _ in range(5):
        kx, ky = rng.uniform(-0.6, 0.6, 2)
        image += 20.0 * np.sin(kx * xs + ky * ys + rng.uniform(0, 2 * np.pi))
    return image


@pytest.fixture(scope="module")
def subpixel():
    return sequences.translation(size=(128, 128), shift=(0.5, 0.25))


# --------------------------------------------------------------------------- the pseudocode's functions


@pytest.mark.parametrize("shape", [(7, 9), (2, 5), (30, 3)])
def test_compute_gradients_is_numpy_gradient(shape):
    image = np.random.default_rng(1).integers(0, 256, shape).astype(np.uint8)
    Ix, Iy = lk.compute_gradients(image)
    np.testing.assert_allclose(Ix, np.gradient(image.astype(float), axis=1), atol=1e-12)
    np.testing.assert_allclose(Iy, np.gradient(image.astype(float), axis=0), atol=1e-12)
    assert Ix.dtype == np.float64


def test_compute_gradients_of_a_plane_is_its_slope():
    ys, xs = np.indices((6, 8), dtype=float)
    Ix, Iy = lk.compute_gradients(3.0 * xs - 2.0 * ys + 7.0)
    np.testing.assert_allclose(Ix, 3.0)
    np.testing.assert_allclose(Iy, -2.0)


def test_extract_local_region_is_centred_odd_and_row_first():
    image = np.arange(70).reshape(7, 10)
    window = lk.extract_local_region(image, 6, 2, 3)
    np.testing.assert_array_equal(window, [[15, 16, 17], [25, 26, 27], [35, 36, 37]])
    assert lk.extract_local_region(image, 6, 2, 3)[1, 1] == image[2, 6]


def test_extract_local_region_clips_at_the_border():
    image = np.arange(70).reshape(7, 10)
    np.testing.assert_array_equal(lk.extract_local_region(image, 0, 0, 5), image[:3, :3])
    np.testing.assert_array_equal(lk.extract_local_region(image, 9, 6, 3), image[5:, 8:])


@pytest.mark.parametrize("args, error, name", [
    ((np.zeros((5, 5)), 2, 2, 4), ValueError, "window_size"),
    ((np.zeros((5, 5)), 5, 2, 3), ValueError, "outside"),
    ((np.zeros((5, 5)), -1, 2, 3), ValueError, "x"),
    ((np.zeros((5, 5)), 2.5, 2, 3), TypeError, "x"),
    ([[1, 2], [3, 4]], TypeError, "image"),
])
def test_extract_local_region_rejects_bad_input(args, error, name):
    if not isinstance(args, tuple):
        args = (args, 0, 0, 1)
    with pytest.raises(error, match=name):
        lk.extract_local_region(*args)


def test_solve_linear_system_is_least_squares():
    rng = np.random.default_rng(2)
    A = rng.normal(0, 10, (49, 2))
    b = rng.normal(0, 5, 49)
    np.testing.assert_allclose(lk.solve_linear_system(A, b), np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-12)


@pytest.mark.parametrize("A", [np.zeros((9, 2)), np.column_stack([np.arange(9.0), np.zeros(9)]),
                               np.column_stack([np.arange(9.0), 2 * np.arange(9.0)])])
def test_solve_linear_system_flags_singular_systems(A):
    """Flat patch, straight edge along y, and an edge in any direction (gradients all parallel)."""
    assert np.all(np.isnan(lk.solve_linear_system(A, np.ones(9))))


def test_solve_linear_system_threshold_is_on_the_window_mean():
    rng = np.random.default_rng(3)
    A = rng.normal(0, 1, (225, 2))
    smallest = np.linalg.eigvalsh(A.T @ A / 225)[0]
    assert np.all(np.isfinite(lk.solve_linear_system(A, np.ones(225), min_eigenvalue=0.9 * smallest)))
    assert np.all(np.isnan(lk.solve_linear_system(A, np.ones(225), min_eigenvalue=1.1 * smallest)))


def test_solve_linear_system_rejects_bad_shapes():
    with pytest.raises(ValueError, match="A must have shape"):
        lk.solve_linear_system(np.zeros((9, 3)), np.zeros(9))
    with pytest.raises(ValueError, match="min_eigenvalue"):
        lk.solve_linear_system(np.ones((9, 2)), np.zeros(9), min_eigenvalue=-1)


# --------------------------------------------------------------------------- dense Lucas-Kanade


@pytest.mark.parametrize("shape, window, shift", [((24, 31), 5, (0.3, -0.2)), ((20, 20), 7, (-0.5, 0.4))])
def test_vectorized_equals_the_loop(shape, window, shift):
    I1, I2 = _pattern(shape), _pattern(shape, shift)
    I1[:, : shape[1] // 3] = 100.0  # a flat region, so that NaN masks are compared too
    I2[:, : shape[1] // 3] = 100.0
    U_loop, V_loop = lk.lucas_kanade_optical_flow(I1, I2, window)
    U, V = lk.lucas_kanade(I1, I2, window)
    np.testing.assert_array_equal(np.isnan(U), np.isnan(U_loop))
    assert np.isnan(U).any() and np.isfinite(U).any()
    np.testing.assert_allclose(U, U_loop, atol=1e-9, rtol=0)
    np.testing.assert_allclose(V, V_loop, atol=1e-9, rtol=0)


def test_equals_skimage_ilk_with_one_warp():
    """ILK (num_warp=1, no Gaussian, no prefilter) is Lucas-Kanade with the gradients of the second
    frame: it equals -lucas_kanade(I2, I1) wherever both solve the system. (Images no larger than
    32 pixels on a side, so that ILK's own pyramid has a single level.)"""
    I1, I2 = _pattern((30, 32), seed=4), _pattern((30, 32), (0.4, -0.3), seed=4)
    v_ilk, u_ilk = optical_flow_ilk(I1, I2, radius=3, num_warp=1, gaussian=False, prefilter=False, dtype=np.float64)
    U, V = lk.lucas_kanade(I2, I1, 7, min_eigenvalue=1e-3)
    ok = np.isfinite(U)
    assert ok.mean() > 0.6
    np.testing.assert_allclose(-U[ok], u_ilk[ok], atol=1e-8)
    np.testing.assert_allclose(-V[ok], v_ilk[ok], atol=1e-8)


def test_subpixel_translation_of_a_photograph_figure(subpixel):
    """The unit's accuracy figure: mean EPE <= 0.1 px at density >= 50%."""
    U, V = lk.lucas_kanade(subpixel.frame1, subpixel.frame2, 15)
    epe = endpoint_error(U, V, subpixel.flow, subpixel.valid)
    dens = density(U, V, subpixel.flow, subpixel.valid)
    assert dens >= 0.5, dens
    assert epe <= 0.1, epe
    assert angular_error(U, V, subpixel.flow, subpixel.valid) < 5.0


def test_nan_at_the_border_and_on_flat_regions():
    I1 = np.full((20, 20), 50.0)
    U, V = lk.lucas_kanade(I1, I1 + 1.0, 5)
    assert np.all(np.isnan(U)) and np.all(np.isnan(V))
    pair = sequences.translation(size=(40, 40))
    U, _ = lk.lucas_kanade(pair.frame1, pair.frame2, 9)
    assert np.all(np.isnan(U[:4])) and np.all(np.isnan(U[:, -4:]))


def test_a_straight_edge_is_the_aperture_problem():
    xs = np.arange(30.0)
    edge = np.tile(255.0 / (1 + np.exp(-(xs - 15))), (30, 1))
    moved = np.tile(255.0 / (1 + np.exp(-(xs - 15.4))), (30, 1))
    U, V = lk.lucas_kanade(edge, moved, 7)
    assert np.all(np.isnan(U))
    assert lk.structure_tensor_min_eigenvalue(edge, 7)[15, 15] == pytest.approx(0.0, abs=1e-9)


def test_structure_tensor_min_eigenvalue_matches_explicit_windows():
    image = _pattern((25, 30), seed=7)
    score = lk.structure_tensor_min_eigenvalue(image, 7)
    Ix, Iy = np.gradient(image, axis=1), np.gradient(image, axis=0)
    for y, x in [(3, 3), (10, 17), (21, 26)]:
        A = np.column_stack([Ix[y - 3:y + 4, x - 3:x + 4].ravel(), Iy[y - 3:y + 4, x - 3:x + 4].ravel()])
        assert score[y, x] == pytest.approx(np.linalg.eigvalsh(A.T @ A / 49)[0], rel=1e-9)
    assert np.isnan(score[2, 10])


BARRON = dict(derivative="five-point", gradient_of="mean")


def test_barron_gradients_solve_the_window_least_squares_problem_built_with_scipy():
    """At interior pixels the flow is numpy's least-squares solution of A d = b, with A the
    five-point derivatives of the mean frame (scipy.ndimage.correlate1d) over the window."""
    I1, I2 = _pattern((40, 44), seed=2), _pattern((40, 44), (0.4, -0.3), seed=2)
    U, V = lk.lucas_kanade(I1, I2, 7, **BARRON)
    kernel = np.array([-1.0, 8.0, 0.0, -8.0, 1.0])[::-1] / 12.0  # correlation weights of f(x-2) .. f(x+2)
    mean = (I1 + I2) / 2
    Ix, Iy = (ndimage.correlate1d(mean, kernel, axis=a) for a in (1, 0))
    for y, x in [(5, 5), (12, 30), (33, 38), (20, 9)]:
        window = (slice(y - 3, y + 4), slice(x - 3, x + 4))
        A = np.column_stack([Ix[window].ravel(), Iy[window].ravel()])
        d = np.linalg.lstsq(A, -(I2 - I1)[window].ravel(), rcond=None)[0]
        np.testing.assert_allclose([U[y, x], V[y, x]], d, atol=1e-9)


def test_the_five_point_derivative_is_exact_on_quartics_and_the_central_one_is_not():
    xs = np.tile(np.arange(12.0), (6, 1))
    image = 0.01 * xs ** 4 - 0.2 * xs ** 3 + xs
    truth = 0.04 * xs ** 3 - 0.6 * xs ** 2 + 1.0
    Ix, _ = lk._flow_gradients(image, image, "five-point", "first")
    np.testing.assert_allclose(Ix[:, 2:-2], truth[:, 2:-2], atol=1e-9)
    Ix_central, _ = lk._flow_gradients(image, image, "central", "first")
    assert np.abs(Ix_central - truth)[:, 2:-2].max() > 0.1


def test_gradients_of_the_mean_frame_make_the_flow_antisymmetric_in_time():
    """Centred in time, swapping the frames negates the flow exactly; with the first frame's
    gradients it does not (the two solutions differ by the second-order term)."""
    I1, I2 = _pattern((36, 40), seed=3), _pattern((36, 40), (0.6, 0.3), seed=3)
    for options, antisymmetric in [(BARRON, True), (dict(gradient_of="mean"), True), ({}, False)]:
        U, V = lk.lucas_kanade(I1, I2, 9, **options)
        U_back, V_back = lk.lucas_kanade(I2, I1, 9, **options)
        np.testing.assert_array_equal(np.isnan(U), np.isnan(U_back))
        gap = np.nanmax(np.abs(U + U_back)) + np.nanmax(np.abs(V + V_back))
        assert (gap < 1e-9) == antisymmetric, (options, gap)


@pytest.mark.parametrize("make", [sequences.translation, sequences.zoom, sequences.rotation, sequences.sinusoid],
                         ids=lambda f: f.__name__)
def test_barron_gradients_are_more_accurate_than_the_pseudocodes(make):
    """Unit 3's claim: the two refinements lower the EPE of a single step on every generated motion."""
    pair = make()
    plain = endpoint_error(*lk.lucas_kanade(pair.frame1, pair.frame2, 15), pair.flow, pair.valid)
    barron = endpoint_error(*lk.lucas_kanade(pair.frame1, pair.frame2, 15, **BARRON), pair.flow, pair.valid)
    assert barron < 0.97 * plain, (barron, plain)


def test_barron_gradients_beat_skimage_ilk_on_the_same_pixels(subpixel):
    """The benchmark's accuracy race (bench_lucas_kanade.py) on the course's 128x128 photograph."""
    U, V = lk.lucas_kanade(subpixel.frame1, subpixel.frame2, 15, **BARRON)
    v, u = optical_flow_ilk(subpixel.frame1, subpixel.frame2, radius=7, num_warp=1, gaussian=False,
                            prefilter=False, dtype=np.float64)
    ours = np.isfinite(U)
    theirs = endpoint_error(np.where(ours, u, np.nan), np.where(ours, v, np.nan), subpixel.flow, subpixel.valid)
    assert endpoint_error(U, V, subpixel.flow, subpixel.valid) < theirs


def test_presmoothing_reduces_the_error_on_a_noisy_pair():
    pair = sequences.translation(size=(96, 96), noise=3.0, seed=1)
    plain = endpoint_error(*lk.lucas_kanade(pair.frame1, pair.frame2, 11), pair.flow, pair.valid)
    smooth = endpoint_error(*lk.lucas_kanade(pair.frame1, pair.frame2, 11, sigma=1.5), pair.flow, pair.valid)
    assert smooth < plain


@pytest.mark.parametrize("kwargs, error, name", [
    (dict(I1=[[1.0]]), TypeError, "I1"),
    (dict(I2=np.zeros((10, 11))), ValueError, "I1 and I2"),
    (dict(window_size=4), ValueError, "window_size"),
    (dict(window_size=1), ValueError, "window_size"),
    (dict(min_eigenvalue=-1.0), ValueError, "min_eigenvalue"),
    (dict(sigma=-0.5), ValueError, "sigma"),
    (dict(derivative="sobel"), ValueError, "derivative"),
    (dict(I2=np.full((10, 10), np.nan)), ValueError, "I2 must hold finite"),
    (dict(gradient_of="second"), ValueError, "gradient_of"),
    (dict(I1=np.zeros((10, 10, 3))), ValueError, "I1"),
])
def test_lucas_kanade_rejects_bad_input(kwargs, error, name):
    args = dict(I1=np.zeros((10, 10)), I2=np.zeros((10, 10)), window_size=3)
    args.update(kwargs)
    with pytest.raises(error, match=name):
        lk.lucas_kanade(**args)


# --------------------------------------------------------------------------- pyramids, warping, iterations


@pytest.mark.parametrize("shape", [(64, 80), (33, 47)])
def test_gaussian_pyramid_matches_cv2_pyrdown(shape):
    image = np.random.default_rng(5).uniform(0, 255, shape)
    pyramid = gaussian_pyramid(image, 2)
    expected = image
    for level in pyramid[1:]:
        expected = cv2.pyrDown(expected)
        np.testing.assert_allclose(level, expected, atol=1e-9)


def test_warp_with_the_border_repeated_is_bilinear_sampling():
    rng = np.random.default_rng(6)
    image = rng.uniform(0, 255, (20, 25))
    U, V = rng.uniform(-2, 2, (2, 20, 25))
    ys, xs = np.indices(image.shape, dtype=float)
    expected = ndimage.map_coordinates(image, [ys + V, xs + U], order=1, mode="nearest")
    np.testing.assert_allclose(warp(image, U, V, fill=None), expected, atol=1e-9)


def test_iterative_and_pyramidal_dense_lk_recover_large_motion():
    pair = sequences.translation(size=(128, 160), shift=(3.0, -2.0), image="astronaut")
    single = endpoint_error(*lk.lucas_kanade(pair.frame1, pair.frame2, 15), pair.flow, pair.valid)
    pyramid = endpoint_error(*lk.iterative_lucas_kanade(pair.frame1, pair.frame2, 15, levels=2, iterations=3),
                             pair.flow, pair.valid)
    assert single > 1.0
    assert pyramid < 0.1


def test_iterative_refinement_converges_beyond_the_small_motion_limit():
    pair = sequences.translation(size=(96, 96), shift=(1.5, 1.0))
    once = endpoint_error(*lk.lucas_kanade(pair.frame1, pair.frame2, 15), pair.flow, pair.valid)
    warped = endpoint_error(*lk.iterative_lucas_kanade(pair.frame1, pair.frame2, 15, iterations=5), pair.flow,
                            pair.valid)
    assert warped < 0.1 < once


# --------------------------------------------------------------------------- sparse pyramidal tracker


@pytest.fixture(scope="module")
def six_pixels():
    pair = sequences.translation(size=(240, 320), shift=(4.8, -3.6), image="astronaut")
    gray = np.clip(pair.frame1, 0, 255).astype(np.uint8)
    points = cv2.goodFeaturesToTrack(gray, maxCorners=100, qualityLevel=0.01, minDistance=7, blockSize=7)
    return pair, points


def test_pyramidal_tracker_figure_six_pixel_translation(six_pixels):
    """The unit's tracking figure: median error <= 0.1 px under a 6-pixel translation, as cv2's."""
    pair, points = six_pixels
    new, status = lk.pyramidal_lucas_kanade(pair.frame1, pair.frame2, points, window_size=15, levels=2)
    assert new.shape == points.shape and new.dtype == np.float32
    assert status.shape == (len(points), 1) and status.dtype == np.uint8
    ok = status.ravel() == 1
    assert ok.mean() > 0.9
    error = np.hypot(*(new.reshape(-1, 2) - points.reshape(-1, 2) - (4.8, -3.6)).T)
    assert np.median(error[ok]) <= 0.1
    g1, g2 = (np.clip(f, 0, 255).astype(np.uint8) for f in (pair.frame1, pair.frame2))
    theirs, st, _ = cv2.calcOpticalFlowPyrLK(g1, g2, points, None, winSize=(15, 15), maxLevel=2,
                                             criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 0.03))
    both = ok & (st.ravel() == 1)
    assert np.median(np.hypot(*(new - theirs).reshape(-1, 2)[both].T)) < 0.1


def test_single_level_tracker_fails_on_six_pixels(six_pixels):
    pair, points = six_pixels
    new, status = lk.pyramidal_lucas_kanade(pair.frame1, pair.frame2, points, levels=0, iterations=1)
    error = np.hypot(*(new.reshape(-1, 2) - points.reshape(-1, 2) - (4.8, -3.6)).T)
    assert np.median(error[status.ravel() == 1]) > 1.0


def test_tracker_keeps_the_n_by_2_layout_and_loses_flat_points():
    pair = sequences.translation(size=(64, 64))
    frame1 = pair.frame1.copy()
    frame2 = pair.frame2.copy()
    frame1[:, :24] = 90.0
    frame2[:, :24] = 90.0
    points = np.array([[10.0, 30.0], [45.0, 30.0]])
    new, status = lk.pyramidal_lucas_kanade(frame1, frame2, points, levels=1)
    assert new.shape == (2, 2) and status.ravel().tolist() == [0, 1]


def test_forward_backward_check_drops_tracks_that_do_not_come_back():
    pair = sequences.translation(size=(96, 96), shift=(1.0, 0.5))
    points = np.array([[40.0, 40.0], [50.0, 60.0], [30.0, 55.0]], np.float32).reshape(-1, 1, 2)

    def tracker(I1, I2, pts):
        new, status = lk.pyramidal_lucas_kanade(I1, I2, pts)
        if I1 is pair.frame2:  # backwards: spoil the second point
            new = new.copy()
            new[1, 0, 0] += 3.0
        return new, status

    new, status, error = lk.forward_backward_check(pair.frame1, pair.frame2, points, threshold=0.5, tracker=tracker)
    assert status.ravel().tolist() == [1, 0, 1]
    assert error[1] == pytest.approx(3.0, abs=0.1) and error[0] < 0.1
    _, status_ours, _ = lk.forward_backward_check(pair.frame1, pair.frame2, points)
    assert status_ours.ravel().tolist() == [1, 1, 1]


@pytest.mark.parametrize("points, error, name", [
    ([[1.0, 2.0]], TypeError, "points"),
    (np.zeros((3, 3)), ValueError, "points"),
    (np.zeros((3, 2, 2)), ValueError, "points"),
    (np.array([[np.nan, 1.0]]), ValueError, "points"),
])
def test_tracker_rejects_bad_points(points, error, name):
    with pytest.raises(error, match=name):
        lk.pyramidal_lucas_kanade(np.zeros((20, 20)), np.zeros((20, 20)), points)


@pytest.mark.parametrize("kwargs, name", [(dict(levels=-1), "levels"), (dict(iterations=0), "iterations"),
                                          (dict(epsilon=-1.0), "epsilon"), (dict(window_size=6), "window_size")])
def test_tracker_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        lk.pyramidal_lucas_kanade(np.zeros((20, 20)), np.zeros((20, 20)), np.zeros((1, 1, 2), np.float32), **kwargs)


@pytest.mark.parametrize("options", [{}, BARRON], ids=["pseudocode", "barron"])
def test_one_level_one_step_iterative_is_plain_lucas_kanade(subpixel, options):
    plain = lk.lucas_kanade(subpixel.frame1, subpixel.frame2, 11, **options)
    iterative = lk.iterative_lucas_kanade(subpixel.frame1, subpixel.frame2, 11, levels=0, iterations=1, **options)
    for a, b in zip(plain, iterative):
        np.testing.assert_array_equal(a, b)
