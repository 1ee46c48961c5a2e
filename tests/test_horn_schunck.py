"""motionlab.flow.horn_schunck against independent truth: the linear system solved directly
(scipy.sparse), SciPy's correlate and map_coordinates, OpenCV's remap, exact ramps and the
generated sequences' exact flow."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import ndimage, sparse
from scipy.sparse.linalg import spsolve

from motionlab.data import sequences
from motionlab.flow import angular_error, endpoint_error, lucas_kanade, warp
from motionlab.flow.horn_schunck import (HS_AVERAGE_KERNEL, horn_schunck, horn_schunck_energy, hs_average,
                                         hs_derivatives, pyramid_levels)


def smooth_pair(shape=(24, 30), shift=(0.4, -0.3), seed=0):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    p = rng.uniform(0, 2 * np.pi, 3)

    def f(px, py):
        return 128 + 40 * np.sin(0.45 * px + p[0]) + 30 * np.cos(0.35 * py + p[1]) + 20 * np.sin(0.25 * (px + py) + p[2])

    return f(x, y), f(x - shift[0], y - shift[1])


def direct_solution(I1, I2, alpha):
    """The minimiser of the Horn-Schunck energy, from its normal equations, solved by scipy.sparse.

    Unknowns (u, v) per pixel; (alpha² L + diag) with L = I - A where A averages the
    neighbours with the paper's weights and repeats the border (built here pixel by pixel).
    """
    Ix, Iy, It = hs_derivatives(I1, I2)
    H, W = Ix.shape
    n = H * W
    rows, cols, vals = [], [], []
    for i in range(H):
        for j in range(W):
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    w = HS_AVERAGE_KERNEL[di + 1, dj + 1]
                    if w:
                        q = min(max(i + di, 0), H - 1) * W + min(max(j + dj, 0), W - 1)
                        rows.append(i * W + j), cols.append(q), vals.append(w)
    A = sparse.csr_matrix((vals, (rows, cols)), shape=(n, n))
    L = sparse.identity(n) - A
    ix, iy, it = Ix.ravel(), Iy.ravel(), It.ravel()
    system = sparse.bmat([[alpha ** 2 * L + sparse.diags(ix * ix), sparse.diags(ix * iy)],
                          [sparse.diags(ix * iy), alpha ** 2 * L + sparse.diags(iy * iy)]], format="csc")
    solution = spsolve(system, -np.concatenate([ix * it, iy * it]))
    return solution[:n].reshape(H, W), solution[n:].reshape(H, W)


# --------------------------------------------------------------------------- derivatives and average

def test_derivatives_are_exact_on_a_moving_ramp():
    y, x = np.mgrid[0:6, 0:8].astype(np.float64)
    I1 = 3.0 * x - 2.0 * y + 7.0
    I2 = I1 + 5.0  # I_t = 5
    Ix, Iy, It = hs_derivatives(I1, I2)
    inner = (slice(0, -1), slice(0, -1))  # the last row/column repeats the frame's border
    assert np.allclose(Ix[inner], 3.0) and np.allclose(Iy[inner], -2.0) and np.allclose(It, 5.0)


def test_derivatives_match_scipy_correlation_with_the_cube_kernels():
    I1, I2 = smooth_pair((9, 11))
    Ix, Iy, It = hs_derivatives(I1, I2)
    kx = np.array([[0, 0, 0], [0, -1, 1], [0, -1, 1]]) / 4.0  # origin at the top-left corner of the cube
    ky = np.array([[0, 0, 0], [0, -1, -1], [0, 1, 1]]) / 4.0
    kt = np.array([[0, 0, 0], [0, 1, 1], [0, 1, 1]]) / 4.0
    c = lambda image, k: ndimage.correlate(image, k, mode="nearest")  # noqa: E731
    assert np.allclose(Ix, c(I1, kx) + c(I2, kx))
    assert np.allclose(Iy, c(I1, ky) + c(I2, ky))
    assert np.allclose(It, c(I2, kt) - c(I1, kt))


def test_derivatives_accept_uint8_without_wraparound():
    I1 = np.array([[250, 10], [0, 255]], np.uint8)
    I2 = np.array([[5, 250], [255, 0]], np.uint8)
    Ix, Iy, It = hs_derivatives(I1, I2)
    assert Ix.dtype == np.float64
    Jx, Jy, Jt = hs_derivatives(I1.astype(float), I2.astype(float))
    assert np.array_equal(Ix, Jx) and np.array_equal(Iy, Jy) and np.array_equal(It, Jt)


def test_average_matches_scipy_correlate_with_the_papers_weights():
    U = np.random.default_rng(1).normal(size=(7, 10))
    kernel = np.array([[1 / 12, 1 / 6, 1 / 12], [1 / 6, 0, 1 / 6], [1 / 12, 1 / 6, 1 / 12]])
    assert np.allclose(hs_average(U), ndimage.correlate(U, kernel, mode="nearest"))
    assert np.isclose(HS_AVERAGE_KERNEL.sum(), 1.0)


def test_average_of_a_constant_is_the_constant():
    assert np.allclose(hs_average(np.full((4, 5), 2.5)), 2.5)


# --------------------------------------------------------------------------- the iteration

def test_jacobi_converges_to_the_directly_solved_minimiser():
    I1, I2 = smooth_pair((12, 15))
    alpha = 8.0
    Ud, Vd = direct_solution(I1, I2, alpha)
    U, V = horn_schunck(I1, I2, alpha=alpha, num_iter=3000, dtype=np.float64)
    assert np.abs(U - Ud).max() < 1e-6 and np.abs(V - Vd).max() < 1e-6


def test_energy_decreases_and_is_minimal_at_the_direct_solution():
    I1, I2 = smooth_pair((12, 15))
    alpha = 8.0
    energies = []
    horn_schunck(I1, I2, alpha=alpha, num_iter=200, dtype=np.float64,
                 callback=lambda k, U, V: energies.append(horn_schunck_energy(I1, I2, U, V, alpha)))
    assert len(energies) == 200
    assert np.all(np.diff(energies) <= 1e-9 * energies[0])
    Ud, Vd = direct_solution(I1, I2, alpha)
    best = horn_schunck_energy(I1, I2, Ud, Vd, alpha)
    assert best <= energies[-1] + 1e-9
    rng = np.random.default_rng(0)
    for _ in range(3):
        assert horn_schunck_energy(I1, I2, Ud + 1e-3 * rng.normal(size=Ud.shape), Vd, alpha) > best


def test_recovers_a_small_translation_of_a_photo():
    pair = sequences.translation(size=(64, 64), shift=(0.5, 0.25))
    U, V = horn_schunck(pair.frame1, pair.frame2, alpha=2.0, num_iter=500)
    assert endpoint_error(U, V, pair.flow, pair.valid) < 0.1
    assert np.all(np.isfinite(U)) and np.all(np.isfinite(V))


def test_defaults_work_on_8bit_frames():
    pair = sequences.translation(size=(96, 96), shift=(0.6, -0.4), quantize=True)
    assert pair.frame1.dtype == np.uint8
    U, V = horn_schunck(pair.frame1, pair.frame2)
    assert endpoint_error(U, V, pair.flow, pair.valid) < 0.15


def test_hs_is_dense_and_no_worse_than_lucas_kanade_in_mean_aae():
    """Unit 4's claim: on unit 3's five generated sequences (translation, zoom, rotation, sinusoid,
    noisy translation), HS at its best alpha (one alpha for all), dense, has a mean AAE no worse
    than LK's over the pixels LK trusts. LK as unit 3 builds it, with the pseudocode's gradients
    (its default); with Barron's it is lower, and notebook 04 says so."""
    pairs = [sequences.translation(), sequences.zoom(), sequences.rotation(), sequences.sinusoid(),
             sequences.translation(noise=2.0)]
    lk = np.mean([angular_error(*lucas_kanade(p.frame1, p.frame2), p.flow, p.valid) for p in pairs])
    best = min(np.mean([angular_error(*horn_schunck(p.frame1, p.frame2, alpha=a, num_iter=300), p.flow, p.valid)
                        for p in pairs]) for a in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0))
    assert best <= lk


def test_warm_start_continues_the_iteration_exactly():
    I1, I2 = smooth_pair()
    U50, V50 = horn_schunck(I1, I2, alpha=5.0, num_iter=50, dtype=np.float64)
    U, V = horn_schunck(I1, I2, alpha=5.0, num_iter=50, U0=U50, V0=V50, dtype=np.float64)
    U100, V100 = horn_schunck(I1, I2, alpha=5.0, num_iter=100, dtype=np.float64)
    assert np.allclose(U, U100, atol=1e-12) and np.allclose(V, V100, atol=1e-12)


def test_tolerance_stops_early_and_near_the_solution():
    I1, I2 = smooth_pair((12, 15))
    steps = []
    U, V = horn_schunck(I1, I2, alpha=8.0, num_iter=5000, tol=1e-5, dtype=np.float64,
                        callback=lambda k, U, V: steps.append(k))
    assert len(steps) < 5000
    Ud, Vd = direct_solution(I1, I2, 8.0)
    assert np.abs(U - Ud).max() < 1e-2


def test_zero_iterations_return_the_initial_flow():
    I1, I2 = smooth_pair()
    U, V = horn_schunck(I1, I2, num_iter=0)
    assert not U.any() and not V.any()
    U0 = np.full(I1.shape, 0.3)
    U, V = horn_schunck(I1, I2, num_iter=0, U0=U0, V0=-U0)
    assert np.allclose(U, 0.3) and np.allclose(V, -0.3)


def test_float32_and_float64_agree():
    I1, I2 = smooth_pair()
    U32, V32 = horn_schunck(I1, I2, num_iter=100)
    U64, V64 = horn_schunck(I1, I2, num_iter=100, dtype=np.float64)
    assert U32.dtype == np.float64
    assert np.abs(U32 - U64).max() < 1e-4 and np.abs(V32 - V64).max() < 1e-4


def test_does_not_modify_its_inputs():
    I1, I2 = smooth_pair()
    a, b = I1.copy(), I2.copy()
    U0 = np.zeros_like(I1)
    horn_schunck(I1, I2, levels=2, U0=U0, V0=U0)
    assert np.array_equal(I1, a) and np.array_equal(I2, b) and not U0.any()


# --------------------------------------------------------------------------- coarse to fine

def test_coarse_to_fine_recovers_a_large_translation_where_one_level_fails():
    pair = sequences.translation(size=(128, 128), shift=(4.3, -2.7))
    one = endpoint_error(*horn_schunck(pair.frame1, pair.frame2), pair.flow, pair.valid)
    many = endpoint_error(*horn_schunck(pair.frame1, pair.frame2, levels="auto"), pair.flow, pair.valid)
    assert many < 0.1 < 1.0 < one


def test_coarse_to_fine_beats_farneback_on_the_stereo_pair():
    pair = sequences.stereo_motorcycle(scale=0.25)
    ours = endpoint_error(*horn_schunck(pair.frame1, pair.frame2, levels="auto"), pair.flow, pair.valid)
    flow = cv2.calcOpticalFlowFarneback(pair.frame1.astype(np.uint8), pair.frame2.astype(np.uint8), None,
                                        0.5, 3, 15, 3, 5, 1.2, 0)
    farneback = endpoint_error(flow[..., 0], flow[..., 1], pair.flow, pair.valid)
    assert ours < farneback


def test_pyramid_levels():
    assert pyramid_levels((480, 640), scale=0.5) == 5  # 480 240 120 60 30
    assert pyramid_levels((480, 640)) == 8  # 480 312 203 132 86 56 36 23.5, then 15.3 < 16
    assert pyramid_levels((20, 20)) == 1
    assert pyramid_levels((64, 64), scale=0.5, min_size=16) == 3


# --------------------------------------------------------------------------- warp

def test_warp_is_exact_for_bilinear_on_a_ramp_and_matches_map_coordinates():
    y, x = np.mgrid[0:10, 0:12].astype(np.float64)
    image = 2.0 * x + 3.0 * y
    U, V = np.full(x.shape, 0.3), np.full(x.shape, -0.6)
    out = warp(image, U, V)
    inside = np.isfinite(out)
    assert np.allclose(out[inside], (2.0 * (x + 0.3) + 3.0 * (y - 0.6))[inside])
    assert np.isnan(out[0]).all() and inside[1:-1, :-1].all()  # row 0 samples y = -0.6: outside


def test_warp_matches_opencv_remap():
    image = np.random.default_rng(2).uniform(0, 255, (20, 25))
    rng = np.random.default_rng(3)
    U, V = rng.uniform(-2, 2, image.shape), rng.uniform(-2, 2, image.shape)
    ours = warp(image, U, V, fill=None)
    y, x = np.mgrid[0:20, 0:25].astype(np.float32)
    theirs = cv2.remap(image.astype(np.float32), x + U.astype(np.float32), y + V.astype(np.float32),
                       cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    assert np.abs(ours - theirs).max() < 255 / 32  # OpenCV quantises the position to 1/32 pixel
    assert np.abs(ours - theirs).mean() < 1.0


def test_warp_brings_the_second_frame_back_with_the_true_flow():
    pair = sequences.translation(size=(64, 64), shift=(2.0, 1.0))
    back = warp(pair.frame2, pair.u, pair.v, order=3)
    inside = np.isfinite(back) & pair.valid
    assert np.abs(back - pair.frame1)[inside].mean() < 0.5 < np.abs(pair.frame2 - pair.frame1)[inside].mean()


# --------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("call, error, name", [
    (lambda I: horn_schunck([[1, 2]], I), TypeError, "I1"),
    (lambda I: horn_schunck(I, I[:-1]), ValueError, "I1 and I2"),
    (lambda I: horn_schunck(I, I.astype(bool)), TypeError, "I2"),
    (lambda I: horn_schunck(I, I, alpha=0), ValueError, "alpha"),
    (lambda I: horn_schunck(I, I, alpha="1"), TypeError, "alpha"),
    (lambda I: horn_schunck(I, I, num_iter=-1), ValueError, "num_iter"),
    (lambda I: horn_schunck(I, I, num_iter=2.5), TypeError, "num_iter"),
    (lambda I: horn_schunck(I, I, levels=0), ValueError, "levels"),
    (lambda I: horn_schunck(I, I, levels="many"), ValueError, "levels"),
    (lambda I: horn_schunck(I, I, median_size=4), ValueError, "median_size"),
    (lambda I: horn_schunck(I, I, scale=1.0), ValueError, "scale"),
    (lambda I: horn_schunck(I, I, tol=-1), ValueError, "tol"),
    (lambda I: horn_schunck(I, I, U0=np.zeros_like(I)), ValueError, "U0 and V0"),
    (lambda I: horn_schunck(I, I, U0=np.zeros((2, 2)), V0=np.zeros((2, 2))), ValueError, "U0"),
    (lambda I: horn_schunck(I, I, dtype=np.int32), ValueError, "dtype"),
    (lambda I: horn_schunck(I, I, callback=3), TypeError, "callback"),
    (lambda I: horn_schunck(np.where(I > 100, np.nan, I), I), ValueError, "I1"),
    (lambda I: warp(I, np.zeros((2, 2)), np.zeros((2, 2))), ValueError, "image and U"),
    (lambda I: warp(I, np.zeros_like(I), np.zeros_like(I), order=2), ValueError, "order"),
    (lambda I: horn_schunck_energy(I, I, np.zeros_like(I), np.zeros_like(I), alpha=-1), ValueError, "alpha"),
    (lambda I: hs_average(np.zeros(3)), ValueError, "U"),
])
def test_bad_input_names_the_argument(call, error, name):
    I = smooth_pair((8, 9))[0]
    with pytest.raises(error, match=name):
        call(I)


# --------------------------------------------------------------------------- lighting

def test_remove_local_mean_matches_scipy_and_removes_an_additive_change():
    from motionlab.flow.horn_schunck import remove_local_mean

    image = np.random.default_rng(4).uniform(0, 255, (30, 40))
    expected = image - ndimage.gaussian_filter(image, 2.0, mode="nearest", truncate=4.0)
    assert np.abs(remove_local_mean(image, 2.0) - expected)[6:-6, 6:-6].max() < 0.05
    assert np.allclose(remove_local_mean(image + 25.0), remove_local_mean(image))
    assert np.allclose(remove_local_mean(1.2 * image), 1.2 * remove_local_mean(image))
    with pytest.raises(ValueError, match="sigma"):
        remove_local_mean(image, 0)


def test_removing_the_local_mean_makes_hs_robust_to_a_lighting_change():
    from motionlab.flow.horn_schunck import remove_local_mean

    pair = sequences.translation(brightness=1.1)
    raw = endpoint_error(*horn_schunck(pair.frame1, pair.frame2, levels="auto"), pair.flow, pair.valid)
    fixed = endpoint_error(*horn_schunck(remove_local_mean(pair.frame1), remove_local_mean(pair.frame2),
                                         levels="auto"), pair.flow, pair.valid)
    assert fixed < 0.2 < 2.0 < raw


# --------------------------------------------------------------------------- hs_iterate

def test_hs_iterate_on_the_cube_derivatives_is_horn_schunck():
    from motionlab.flow.horn_schunck import hs_iterate

    I1, I2 = smooth_pair()
    U, V = hs_iterate(*hs_derivatives(I1, I2), alpha=3.0, num_iter=40)
    Ur, Vr = horn_schunck(I1, I2, alpha=3.0, num_iter=40, dtype=np.float64)
    assert np.allclose(U, Ur, atol=1e-12) and np.allclose(V, Vr, atol=1e-12)


def test_hs_iterate_on_exact_derivatives_of_a_ramp_finds_the_normal_flow():
    """I = 2x + y moving by (0.3, 0.1): It = -(2*0.3 + 0.1) everywhere. Only the normal flow
    (along the gradient (2, 1)) is determined, and with a zero start the iteration stays on it."""
    from motionlab.flow.horn_schunck import hs_iterate

    shape = (10, 12)
    Ix, Iy, It = np.full(shape, 2.0), np.full(shape, 1.0), np.full(shape, -0.7)
    U, V = hs_iterate(Ix, Iy, It, alpha=1.0, num_iter=500)
    normal = 0.7 / 5.0 * np.array([2.0, 1.0])  # -It / |grad|^2 * grad
    assert np.allclose(U, normal[0], atol=1e-6) and np.allclose(V, normal[1], atol=1e-6)


def test_hs_iterate_bad_input():
    from motionlab.flow.horn_schunck import hs_iterate

    Z = np.zeros((4, 5))
    with pytest.raises(ValueError, match="Ix and It"):
        hs_iterate(Z, Z, np.zeros((4, 4)))
    with pytest.raises(ValueError, match="alpha"):
        hs_iterate(Z, Z, Z, alpha=-2.0)
    with pytest.raises(TypeError, match="Iy"):
        hs_iterate(Z, "x", Z)


# --------------------------------------------------------------------------- the fast solver

@pytest.mark.parametrize("shape", [(12, 15), (13, 16), (1, 7)])
def test_sor_reaches_the_directly_solved_minimiser_the_jacobi_iteration_reaches(shape):
    I1, I2 = smooth_pair(shape)
    Ud, Vd = direct_solution(I1, I2, 8.0)
    Uj, Vj = horn_schunck(I1, I2, alpha=8.0, num_iter=3000, dtype=np.float64)
    Us, Vs = horn_schunck(I1, I2, alpha=8.0, num_iter=400, dtype=np.float64, solver="sor")
    assert np.abs(Us - Ud).max() < 1e-9 and np.abs(Vs - Vd).max() < 1e-9
    assert np.abs(Us - Uj).max() < 1e-6 and np.abs(Vs - Vj).max() < 1e-6


def test_sor_stops_once_no_component_moves_by_more_than_tol():
    I1, I2 = smooth_pair((12, 15))
    Ud, Vd = direct_solution(I1, I2, 8.0)
    sweeps = []
    U, V = horn_schunck(I1, I2, alpha=8.0, num_iter=5000, tol=1e-9, dtype=np.float64, solver="sor",
                        callback=lambda k, U, V: sweeps.append(k))
    assert len(sweeps) < 1000 and np.abs(U - Ud).max() < 1e-7 and np.abs(V - Vd).max() < 1e-7


def test_sor_needs_several_times_fewer_iterations_than_jacobi():
    I1, I2 = smooth_pair((24, 30))
    Ud, _ = direct_solution(I1, I2, 8.0)

    def error(solver, n):
        return np.abs(horn_schunck(I1, I2, alpha=8.0, num_iter=n, dtype=np.float64, solver=solver)[0] - Ud).max()

    assert error("sor", 50) < error("jacobi", 200)


def test_pyramid_with_sor_converges_to_the_pyramid_with_jacobi():
    pair = sequences.translation(size=(40, 48), shift=(2.2, -1.3))
    Uj, Vj = horn_schunck(pair.frame1, pair.frame2, levels=2, num_iter=3000, dtype=np.float64, solver="jacobi")
    Us, Vs = horn_schunck(pair.frame1, pair.frame2, levels=2, num_iter=300, dtype=np.float64, solver="sor",
                          fast_warp=False)
    assert np.abs(Us - Uj).max() < 1e-3 and np.abs(Vs - Vj).max() < 1e-3


def test_the_default_pyramid_is_as_accurate_as_the_jacobi_pyramid_on_a_large_translation():
    pair = sequences.translation(size=(96, 96), shift=(4.3, -2.7))
    jacobi = endpoint_error(*horn_schunck(pair.frame1, pair.frame2, levels="auto", solver="jacobi"), pair.flow, pair.valid)
    default = endpoint_error(*horn_schunck(pair.frame1, pair.frame2, levels="auto"), pair.flow, pair.valid)
    assert default < 0.1 and jacobi < 0.1


def test_one_level_defaults_to_the_papers_jacobi_and_a_pyramid_to_sor():
    """The defaults are what the docstring says: Jacobi, 100 iterations on one level; on a pyramid SOR, 8 sweeps
    per warp and the cv2.remap warp; solver="jacobi" on a pyramid, 100 iterations and the B-spline warp."""
    I1, I2 = smooth_pair()

    def same(a, b):
        return all(np.array_equal(x, y) for x, y in zip(a, b))

    assert same(horn_schunck(I1, I2), horn_schunck(I1, I2, num_iter=100, solver="jacobi"))
    assert same(horn_schunck(I1, I2, levels=2), horn_schunck(I1, I2, levels=2, solver="sor", num_iter=8, fast_warp=True))
    assert same(horn_schunck(I1, I2, levels=2, solver="jacobi"),
                horn_schunck(I1, I2, levels=2, solver="jacobi", num_iter=100, fast_warp=False))
    assert not same(horn_schunck(I1, I2, levels=2), horn_schunck(I1, I2, levels=2, solver="jacobi"))


# --------------------------------------------------------------------------- robust

def test_charbonnier_weight_is_the_derivative_of_the_penalty_in_s_squared():
    from motionlab.flow.horn_schunck import charbonnier, charbonnier_weight

    s2 = np.array([0.0, 1e-4, 0.3, 2.0, 50.0])
    for exponent in (0.45, 0.5, 1.0):
        h = 1e-6
        numeric = (charbonnier(s2 + h, 0.1, exponent) - charbonnier(s2, 0.1, exponent)) / h
        assert np.allclose(charbonnier_weight(s2, 0.1, exponent), numeric, rtol=1e-4)
    assert np.allclose(charbonnier(np.array([9.0]), 1e-6), 3.0)  # ~|s| for s >> epsilon


def test_charbonnier_weight_in_place_and_on_a_scalar_is_the_same_derivative():
    from motionlab.flow.horn_schunck import charbonnier, charbonnier_weight

    h = 1e-6
    for exponent in (0.45, 0.5):
        numeric = (charbonnier(0.3 + h, 0.1, exponent) - charbonnier(0.3, 0.1, exponent)) / h
        assert np.isclose(float(charbonnier_weight(0.3, 0.1, exponent)), numeric, rtol=1e-4)
        s2 = np.array([0.0, 0.3, 2.0])
        expected = (charbonnier(s2 + h, 0.1, exponent) - charbonnier(s2, 0.1, exponent)) / h
        result = charbonnier_weight(s2, 0.1, exponent, out=s2)
        assert result is s2 and np.allclose(s2, expected, rtol=1e-4)


@pytest.mark.parametrize("make, bound", [(lambda: sequences.translation(size=(96, 96), shift=(1.0, 0.5)), 0.1),
                                         (lambda: sequences.rotation(size=(96, 96), degrees=2.0), 0.15),
                                         (lambda: sequences.translation(size=(96, 96), shift=(4.3, -2.7)), 0.25)])
def test_robust_recovers_the_generated_flows(make, bound):
    """Within a fraction of a pixel of the exact flow (each frame is normalised on its own, so the
    content that enters or leaves a small frame costs some accuracy: the bounds say how much)."""
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = make()
    assert endpoint_error(*robust_horn_schunck(pair.frame1, pair.frame2), pair.flow, pair.valid) < bound


@pytest.mark.parametrize("median_size", [1, 5])
def test_the_charbonnier_penalty_beats_the_quadratic_one_at_an_occlusion_boundary(median_size):
    """Everything else equal (exponent 1 is the quadratic penalty): the robust smoothness term lets the
    flow jump at the square's edge, and the robust data term discounts the occluded pixels."""
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = sequences.moving_square()
    square = np.hypot(pair.flow[..., 0], pair.flow[..., 1]) > 0
    edge = pair.valid & ndimage.binary_dilation(square, iterations=4) & ~ndimage.binary_erosion(square, iterations=4)

    def error(exponent):
        U, V = robust_horn_schunck(pair.frame1, pair.frame2, exponent=exponent, median_size=median_size)
        return endpoint_error(U, V, pair.flow, edge)

    assert error(0.5) < 0.9 * error(1.0)


def test_a_highlight_pulls_the_charbonnier_flow_less_than_the_quadratic_one():
    """A bright spot in the second frame only (a specular highlight): an outlier of the data term.
    Without the median filter, which removes outliers too, the penalty alone makes the difference."""
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = sequences.translation(size=(96, 96), shift=(1.0, 0.5))
    y, x = np.mgrid[0:96, 0:96]
    frame2 = np.where(np.hypot(x - 40, y - 50) < 6, 255.0, pair.frame2)
    near = pair.valid & (np.hypot(x - 40, y - 50) < 16)

    def error(exponent):
        U, V = robust_horn_schunck(pair.frame1, frame2, exponent=exponent, median_size=1)
        return endpoint_error(U, V, pair.flow, near)

    assert error(0.5) < 0.5 * error(1.0)


def test_robust_survives_notebook_04s_lighting_change():
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = sequences.translation(brightness=1.1)
    robust = endpoint_error(*robust_horn_schunck(pair.frame1, pair.frame2), pair.flow, pair.valid)
    quadratic = endpoint_error(*horn_schunck(pair.frame1, pair.frame2, levels="auto"), pair.flow, pair.valid)
    assert robust < 0.2 < 2.0 < quadratic


@pytest.mark.parametrize("c", [0.25, 0.3, 0.5, 2.0, 3.7, 4.0])   # powers of two scale exactly; 0.3 and 3.7 do not
def test_robust_flow_is_invariant_to_the_frames_contrast(c):
    """Both frames times c: the flow changes by < 1% (mean EPE between the flows / mean magnitude);
    the quadratic pyramid's alpha is in grey levels, and its flow does change."""
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = sequences.rotation(size=(96, 128), degrees=2.0)

    def change(method):
        U, V = method(pair.frame1, pair.frame2)
        Uc, Vc = method(c * pair.frame1, c * pair.frame2)
        return np.mean(np.hypot(Uc - U, Vc - V)) / np.mean(np.hypot(U, V))

    robust = change(robust_horn_schunck)
    assert robust < 0.01
    assert change(lambda a, b: horn_schunck(a, b, levels="auto")) > 100 * robust  # the test can tell


def test_robust_accepts_uint8_and_leaves_its_inputs_alone():
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = sequences.translation(size=(64, 64), shift=(1.0, 0.5), quantize=True)
    a, b = pair.frame1.copy(), pair.frame2.copy()
    U, V = robust_horn_schunck(pair.frame1, pair.frame2)
    assert U.dtype == np.float64 and np.isfinite(U).all() and np.isfinite(V).all()
    assert np.array_equal(pair.frame1, a) and np.array_equal(pair.frame2, b)
    assert endpoint_error(U, V, pair.flow, pair.valid) < 0.1


@pytest.mark.parametrize("kwargs, error, name", [
    (dict(smoothness=0), ValueError, "smoothness"),
    (dict(epsilon=-1), ValueError, "epsilon"),
    (dict(exponent=1.5), ValueError, "exponent"),
    (dict(texture=2), ValueError, "texture"),
    (dict(normalize="yes"), ValueError, "normalize"),
    (dict(levels="many"), ValueError, "levels"),
    (dict(omega=2.0), ValueError, "omega"),
    (dict(median_size=4), ValueError, "median_size"),
    (dict(warps=0), ValueError, "warps"),
    (dict(finest_warps=0), ValueError, "finest_warps"),
])
def test_robust_bad_input_names_the_argument(kwargs, error, name):
    from motionlab.flow.horn_schunck import robust_horn_schunck

    I = smooth_pair((20, 24))[0]
    with pytest.raises(error, match=name):
        robust_horn_schunck(I, I, **kwargs)


def test_bad_solver_names_the_argument():
    I = smooth_pair((8, 9))[0]
    with pytest.raises(ValueError, match="solver"):
        horn_schunck(I, I, solver="multigrid")
    with pytest.raises(ValueError, match="omega"):
        horn_schunck(I, I, solver="sor", omega=2.5)


# --------------------------------------------------------------------------- Middlebury

MIDDLEBURY = Path(os.environ.get("MIDDLEBURY_DIR", Path(__file__).resolve().parents[2] / "shared" / "data"
                                 / "middlebury-training"))
_MIDDLEBURY_SEQUENCES = ["Dimetrodon", "Grove2", "Grove3", "Hydrangea", "RubberWhale", "Urban2", "Urban3", "Venus"]


@pytest.mark.middlebury
@pytest.mark.skipif(not (MIDDLEBURY / "other-gt-flow").is_dir(),
                    reason=f"Middlebury training data not found at {MIDDLEBURY} (set MIDDLEBURY_DIR)")
def test_robust_defaults_beat_the_quadratic_pyramid_on_middlebury():
    """Mean EPE over the eight training sequences against their ground truth (about 5 s)."""
    from motionlab.flow import read_flo
    from motionlab.flow.horn_schunck import robust_horn_schunck

    robust, quadratic = [], []
    for name in _MIDDLEBURY_SEQUENCES:
        I1, I2 = (cv2.imread(str(MIDDLEBURY / "other-data" / name / f"frame1{k}.png"), cv2.IMREAD_GRAYSCALE)
                  for k in (0, 1))
        truth = read_flo(MIDDLEBURY / "other-gt-flow" / name / "flow10.flo")
        robust.append(endpoint_error(*robust_horn_schunck(I1, I2), truth))
        quadratic.append(endpoint_error(*horn_schunck(I1, I2, levels="auto", solver="sor", num_iter=8,
                                                      fast_warp=True), truth))
    print(f"Middlebury mean EPE: robust {np.mean(robust):.3f}, quadratic pyramid (fast options) "
          f"{np.mean(quadratic):.3f}")
    assert np.mean(robust) <= 0.374 and np.mean(robust) < np.mean(quadratic)


def test_robust_finest_warps_trades_boundary_accuracy_for_time():
    """One warp at the finest level (the speed option) leaves the square's edge less sharp than three,
    the default; with the default the robust penalty's gain over the quadratic one stays."""
    from motionlab.flow.horn_schunck import robust_horn_schunck

    pair = sequences.moving_square()
    square = np.hypot(pair.flow[..., 0], pair.flow[..., 1]) > 0
    edge = pair.valid & ndimage.binary_dilation(square, iterations=4) & ~ndimage.binary_erosion(square, iterations=4)
    default = endpoint_error(*robust_horn_schunck(pair.frame1, pair.frame2), pair.flow, edge)
    three = endpoint_error(*robust_horn_schunck(pair.frame1, pair.frame2, finest_warps=3), pair.flow, edge)
    one = endpoint_error(*robust_horn_schunck(pair.frame1, pair.frame2, finest_warps=1), pair.flow, edge)
    assert default == three and one > 1.1 * three
