"""Benchmark: motionlab.kalman.filter against filterpy and cv2.KalmanFilter (run by hand, not a test).

100,000 steps of the 2-D constant-velocity model (4 states, 2 measured positions), the same
measurements for all three, double precision. filterpy and OpenCV run their usual per-step
``predict(); update(z)`` / ``predict(); correct(z)`` loop from Python; motionlab runs its batch
filter (once with the default steady-state shortcut, once with ``steady_rtol=0``, the plain
loop). A second pass drops 5 % of the measurements at random (missing data), which sends the
batch filter back to its step-by-step loop after every gap until the covariance settles.

Usage: python benchmarks/bench_kalman.py [--steps N] [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from motionlab import kalman


def best_time(function, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        out = function()
        times.append(time.perf_counter() - start)
    return min(times), out


def run_filterpy(Z, F, H, Q, R, x0, P0):
    from filterpy.kalman import KalmanFilter

    f = KalmanFilter(dim_x=4, dim_z=2)
    f.F, f.H, f.Q, f.R, f.x, f.P = F, H, Q, R, x0.copy(), P0.copy()
    xs = np.empty((len(Z), 4))
    for k, z in enumerate(Z):
        f.predict()
        f.update(None if np.isnan(z[0]) else z)
        xs[k] = f.x
    return xs


def run_opencv(Z, F, H, Q, R, x0, P0):
    kf = cv2.KalmanFilter(4, 2, 0, cv2.CV_64F)
    kf.transitionMatrix, kf.measurementMatrix = F.copy(), H.copy()
    kf.processNoiseCov, kf.measurementNoiseCov = Q.copy(), R.copy()
    kf.statePost, kf.errorCovPost = x0.reshape(4, 1).copy(), P0.copy()
    xs = np.empty((len(Z), 4))
    for k, z in enumerate(Z):
        kf.predict()
        if np.isnan(z[0]):
            kf.statePost, kf.errorCovPost = kf.statePre.copy(), kf.errorCovPre.copy()
        else:
            kf.correct(z.reshape(2, 1))
        xs[k] = kf.statePost[:, 0]
    return xs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    F, H, Q, R = kalman.constant_velocity_model(2, 1.0, process_var=0.1, measurement_var=4.0)
    rng = np.random.default_rng(0)
    truth = np.cumsum(rng.normal(scale=0.3, size=(args.steps, 2)), axis=0).cumsum(axis=0) * 0.01
    x0, P0 = np.zeros(4), 100.0 * np.eye(4)
    for label, drop in (("all measurements", 0.0), ("5% missing", 0.05)):
        Z = truth + rng.normal(scale=2.0, size=truth.shape)
        Z[rng.random(args.steps) < drop] = np.nan
        t_fast, fast = best_time(lambda: kalman.batch_filter(Z, F, H, Q, R, x0, P0).x, args.repeat)
        t_loop, loop = best_time(lambda: kalman.batch_filter(Z, F, H, Q, R, x0, P0, steady_rtol=0).x, args.repeat)
        t_fp, fp = best_time(lambda: run_filterpy(Z, F, H, Q, R, x0, P0), max(1, args.repeat - 1))
        t_cv, cv = best_time(lambda: run_opencv(Z, F, H, Q, R, x0, P0), args.repeat)
        scale = np.abs(fp).max()
        print(f"{args.steps} steps, 4 states, 2 measurements, {label}")
        print(f"  motionlab.kalman.filter            {t_fast * 1e3:9.1f} ms   "
              f"max |x - filterpy| / max |x| = {np.abs(fast - fp).max() / scale:.1e}")
        print(f"  motionlab.kalman.filter (plain)    {t_loop * 1e3:9.1f} ms   "
              f"max |x - filterpy| / max |x| = {np.abs(loop - fp).max() / scale:.1e}")
        print(f"  filterpy KalmanFilter loop         {t_fp * 1e3:9.1f} ms")
        print(f"  cv2.KalmanFilter loop              {t_cv * 1e3:9.1f} ms   "
              f"max |x - filterpy| / max |x| = {np.abs(cv - fp).max() / scale:.1e}")
        print(f"  ratio filterpy / motionlab: {t_fp / t_fast:6.1f}x   (plain loop: {t_fp / t_loop:.1f}x)")
        print(f"  ratio cv2 / motionlab:      {t_cv / t_fast:6.1f}x   (plain loop: {t_cv / t_loop:.1f}x)")


if __name__ == "__main__":
    main()


def rows(quick: bool = False, steps: int | None = None, repeat: int | None = None) -> dict:
    """The same race as :func:`main`, as rows for ``benchmarks/run_all.py`` (REPORT.md).

    The warm-up is a 1,000-step run of each contender (a full-length one would double
    filterpy's share of the budget for nothing). Two timed runs each by default: filterpy's
    loop alone takes seconds per run, and ``make bench`` has ten minutes for everything.
    """
    import _harness as H

    steps = steps or (20_000 if quick else 100_000)
    repeat = repeat or 2
    F, H_, Q, R = kalman.constant_velocity_model(2, 1.0, process_var=0.1, measurement_var=4.0)
    rng = np.random.default_rng(0)
    truth = np.cumsum(rng.normal(scale=0.3, size=(steps, 2)), axis=0).cumsum(axis=0) * 0.01
    x0, P0 = np.zeros(4), 100.0 * np.eye(4)
    speed, targets = [], []
    for label, drop in (("all measurements", 0.0), ("5% missing", 0.05)):
        Z = truth + rng.normal(scale=2.0, size=truth.shape)
        Z[rng.random(steps) < drop] = np.nan
        contenders = {"batch": lambda Z=Z: kalman.batch_filter(Z, F, H_, Q, R, x0, P0).x,
                      "plain": lambda Z=Z: kalman.batch_filter(Z, F, H_, Q, R, x0, P0, steady_rtol=0).x,
                      "filterpy": lambda Z=Z: run_filterpy(Z, F, H_, Q, R, x0, P0),
                      "cv2": lambda Z=Z: run_opencv(Z, F, H_, Q, R, x0, P0)}
        short = Z[:1000]  # warm-up
        kalman.batch_filter(short, F, H_, Q, R, x0, P0), kalman.batch_filter(short, F, H_, Q, R, x0, P0, steady_rtol=0)
        run_filterpy(short, F, H_, Q, R, x0, P0), run_opencv(short, F, H_, Q, R, x0, P0)
        timings, states = H.race(contenders, repeat=repeat, warmup=0)
        scale = np.abs(states["filterpy"]).max()
        agree = max(np.abs(states[k] - states["filterpy"]).max() / scale for k in ("batch", "plain", "cv2"))
        size = f"{steps:,} steps, 4 states, 2 measured, {label}"
        for ours_key, ours_name in (("batch", "kalman.filter (batch)"), ("plain", "kalman.filter (steady_rtol=0)")):
            for peer_key, peer_name in (("filterpy", "filterpy KalmanFilter loop"), ("cv2", "cv2.KalmanFilter loop")):
                speed.append(H.speed_row("Kalman filter", ours_name, timings[ours_key], peer_name, timings[peer_key],
                                         size, f"max relative difference to filterpy {agree:.1e}"))
        ratio = timings["filterpy"].median / timings["batch"].median
        targets.append(H.target(f"Kalman batch at least as fast as filterpy, {label} (unit 5)",
                                "filterpy's time / ours >= 1", f"{ratio:.1f}x", ratio >= 1))
    return H.result(speed, targets=targets)
