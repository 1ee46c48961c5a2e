"""Benchmark: motionlab.kalman.batch_filter against filterpy and cv2.KalmanFilter (run by hand, not a test).

100,000 steps of the 2-D constant-velocity model (4 states, 2 measured positions), the same
measurements for all three, double precision. filterpy and OpenCV run their usual per-step
``predict(); update(z)`` / ``predict(); correct(z)`` loop from Python; ``kalman.batch_filter``
is the same loop over motionlab's one-step predict and update. A second pass drops 5 % of the
measurements at random (missing data). The target: within 2x of filterpy per step.

Usage: python benchmarks/bench_kalman.py [--quick] [--steps N] [--repeat R]
"""

from __future__ import annotations

import cv2
import numpy as np

import _harness as harness
from motionlab import kalman

#: The speed target: our time per step at most this many times filterpy's.
TARGET = 2.0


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


def rows(quick: bool = False, steps: int | None = None, repeat: int | None = None) -> dict:
    """The race, as rows for ``benchmarks/run_all.py`` (REPORT.md).

    The warm-up is a 1,000-step run of each contender (a full-length one would double
    filterpy's share of the budget for nothing). Two timed runs each by default: filterpy's
    loop alone takes seconds per run, and ``make bench`` has ten minutes for everything.
    """
    steps = steps or (20_000 if quick else 100_000)
    repeat = repeat or 2
    F, H, Q, R = kalman.constant_velocity_model(2, 1.0, process_var=0.1, measurement_var=4.0)
    rng = np.random.default_rng(0)
    truth = np.cumsum(rng.normal(scale=0.3, size=(steps, 2)), axis=0).cumsum(axis=0) * 0.01
    x0, P0 = np.zeros(4), 100.0 * np.eye(4)
    speed, targets = [], []
    for label, drop in (("all measurements", 0.0), ("5% missing", 0.05)):
        Z = truth + rng.normal(scale=2.0, size=truth.shape)
        Z[rng.random(steps) < drop] = np.nan
        contenders = {"ours": lambda Z=Z: kalman.batch_filter(Z, F, H, Q, R, x0, P0).x,
                      "filterpy": lambda Z=Z: run_filterpy(Z, F, H, Q, R, x0, P0),
                      "cv2": lambda Z=Z: run_opencv(Z, F, H, Q, R, x0, P0)}
        short = Z[:1000]  # warm-up
        kalman.batch_filter(short, F, H, Q, R, x0, P0), run_filterpy(short, F, H, Q, R, x0, P0)
        run_opencv(short, F, H, Q, R, x0, P0)
        timings, states = harness.race(contenders, repeat=repeat, warmup=0)
        scale = np.abs(states["filterpy"]).max()
        agree = max(np.abs(states[k] - states["filterpy"]).max() / scale for k in ("ours", "cv2"))
        size = f"{steps:,} steps, 4 states, 2 measured, {label}"
        for peer_key, peer_name in (("filterpy", "filterpy KalmanFilter loop"), ("cv2", "cv2.KalmanFilter loop")):
            speed.append(harness.speed_row("Kalman filter", "kalman.batch_filter", timings["ours"], peer_name,
                                           timings[peer_key], size, f"max relative difference to filterpy {agree:.1e}"))
        ratio = timings["ours"].median / timings["filterpy"].median
        per_step = f"{timings['ours'].median / steps * 1e6:.1f} µs vs {timings['filterpy'].median / steps * 1e6:.1f} µs"
        targets.append(harness.target(f"Kalman batch_filter within {TARGET:g}x of filterpy per step, {label} (unit 5)",
                                      f"our time per step / filterpy's <= {TARGET:g}",
                                      f"{ratio:.2f}x ({per_step} per step)", ratio <= TARGET))
    return harness.result(speed, targets=targets)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [(("--steps",), dict(type=int, default=None)),
                                         (("--repeat",), dict(type=int, default=None))], argv)


if __name__ == "__main__":
    main()
