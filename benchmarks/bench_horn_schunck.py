"""Horn-Schunck side by side: speed against Farneback.

Run by hand (not a test): ``.venv/bin/python benchmarks/bench_horn_schunck.py [--quick] [--repeat N]``.

100 Jacobi iterations of ``motionlab.flow.horn_schunck`` (levels=1, float32 and float64) on a
640x480 pair (Middlebury Grove2, or a generated pair without the data; MIDDLEBURY_DIR overrides
its folder), against ``cv2.calcOpticalFlowFarneback`` (its usual parameters) on the same pair,
their runs interleaved, and the ratio (target: at most 5x Farneback's time). The accuracy on
Middlebury, against ILK, DIS and the others, is ``bench_accuracy.py``'s.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

import _harness as harness
from motionlab.flow.horn_schunck import horn_schunck

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MIDDLEBURY_DIR", ROOT.parent / "shared" / "data" / "middlebury-training"))


def speed_pair():
    """Grove2 (640x480) when the data is there, else a generated 640x480 pair."""
    if (DATA / "other-data" / "Grove2").is_dir():
        frames = [cv2.imread(str(DATA / "other-data" / "Grove2" / f"frame1{k}.png"), cv2.IMREAD_GRAYSCALE)
                  for k in (0, 1)]
        return "Middlebury Grove2", frames[0], frames[1]
    from motionlab.data import sequences

    pair = sequences.translation(size=(480, 640), shift=(0.6, 0.3), quantize=True)
    return "generated translation", pair.frame1, pair.frame2


def rows(quick: bool = False, repeat: int | None = None) -> dict:
    """The speed race, as rows for ``benchmarks/run_all.py`` (REPORT.md).

    (The Middlebury table is in ``bench_accuracy.py``, with the other dense methods.)
    """
    repeat = repeat or (3 if quick else 7)
    name, I1, I2 = speed_pair()
    contenders = {"farneback": lambda: cv2.calcOpticalFlowFarneback(I1, I2, None, 0.5, 3, 15, 3, 5, 1.2, 0),
                  "hs32": lambda: horn_schunck(I1, I2, num_iter=100),
                  "hs64": lambda: horn_schunck(I1, I2, num_iter=100, dtype=np.float64)}
    timings, _ = harness.race(contenders, repeat=repeat)
    size = f"{name}, {I1.shape[1]}x{I1.shape[0]}, 100 iterations"
    speed = [harness.speed_row("Horn-Schunck vs Farneback", "horn_schunck (float32)", timings["hs32"],
                               "cv2.calcOpticalFlowFarneback", timings["farneback"], size,
                               f"OpenCV on {cv2.getNumThreads()} thread(s)"),
             harness.speed_row("Horn-Schunck vs Farneback", "horn_schunck (float64)", timings["hs64"],
                               "cv2.calcOpticalFlowFarneback", timings["farneback"], size)]
    ratio = timings["hs32"].median / timings["farneback"].median
    targets = [harness.target("Horn-Schunck 100 iterations at 640x480 <= 5x Farneback (unit 4)", "our time / Farneback's <= 5",
                              f"{ratio:.2f}x (float32; float64 "
                              f"{timings['hs64'].median / timings['farneback'].median:.2f}x)", ratio <= 5)]
    return harness.result(speed, targets=targets)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [(("--repeat",), dict(type=int, default=None))], argv)


if __name__ == "__main__":
    main()
