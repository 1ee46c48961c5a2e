"""Sobel gradients on a 1920x1080 gray frame: motionlab.filters against cv2.Sobel and scipy.ndimage.sobel.

Run by hand (not a timed test):  python benchmarks/bench_filters.py [--quick] [--repeat 15] [--threads N]

Every contender computes both gx and gy in float64 with reflect-101 borders (OpenCV's
default, SciPy's 'mirror'), from a uint8 frame and from a float64 frame. The script first
checks that all three agree (to 1e-9), so the race is a fair one; then each is warmed up
and timed ``--repeat`` times, the contenders' runs interleaved round by round (so that a
change of load on a shared machine hits all of them alike). It prints the medians and the
speed-ups. The target (unit 2) is within 3x of
scipy.ndimage. NumPy and SciPy run on one thread here; OpenCV uses its thread pool.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.ndimage as ndi

import _harness as harness
from motionlab import filters

OURS = "motionlab.filters.sobel_gradients"
OPENCV = "cv2.Sobel (CV_64F) x2"
SCIPY = "scipy.ndimage.sobel x2"
TARGET = 3.0


def contenders(image) -> dict:
    return {
        OURS: lambda: filters.sobel_gradients(image),
        OPENCV: lambda: (cv2.Sobel(image, cv2.CV_64F, 1, 0, ksize=3), cv2.Sobel(image, cv2.CV_64F, 0, 1, ksize=3)),
        SCIPY: lambda: (ndi.sobel(image, axis=1, output=np.float64, mode="mirror"),
                        ndi.sobel(image, axis=0, output=np.float64, mode="mirror")),
    }


def frames() -> dict:
    rng = np.random.default_rng(0)
    frame_u8 = cv2.GaussianBlur(rng.integers(0, 256, (1080, 1920), dtype=np.uint8), (5, 5), 1.5)
    return {"uint8": frame_u8, "float64": frame_u8.astype(np.float64)}


def run(repeat: int) -> dict:
    """``{dtype: {contender: Timing}}``, after checking that the contenders agree."""
    timings = {}
    for label, image in frames().items():
        funcs = contenders(image)
        ours_x, ours_y = funcs[OURS]()
        for name, func in funcs.items():
            gx, gy = func()
            assert np.abs(gx - ours_x).max() < 1e-9 and np.abs(gy - ours_y).max() < 1e-9, name
        timings[label], _ = harness.race(funcs, repeat=repeat, warmup=1)
    return timings


def rows(quick: bool = False, repeat: int | None = None, threads: int | None = None) -> dict:
    """The race on both frames, as rows for ``benchmarks/run_all.py`` (REPORT.md)."""
    repeat = repeat or (5 if quick else 15)
    if threads is not None:
        cv2.setNumThreads(threads)
    timings = run(repeat)
    speed, targets = [], []
    for label, results in timings.items():
        size = f"1920x1080 {label}, gx and gy"
        for peer in (SCIPY, OPENCV):
            speed.append(harness.speed_row("Sobel gradients (unit 2)", OURS, results[OURS], peer, results[peer], size,
                                           "float64 output, reflect-101 borders"))
        ratio = results[OURS].median / results[SCIPY].median
        targets.append(harness.target(f"Sobel within {TARGET:g}x of scipy.ndimage ({label} frame, unit 2)",
                                      f"our time / scipy.ndimage.sobel time <= {TARGET:g}", f"{ratio:.2f}x",
                                      ratio <= TARGET))
    notes = ["cv2.Sobel runs on OpenCV's thread pool and with SIMD kernels; the library is NumPy on one thread, "
             "in two separable passes from one padded copy."]
    return harness.result(speed, [], targets, notes)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [(("--repeat",), dict(type=int, default=None)),
                                         (("--threads",), dict(type=int, default=None,
                                                               help="cv2.setNumThreads (default: OpenCV's choice)"))],
                         argv)


if __name__ == "__main__":
    main()
