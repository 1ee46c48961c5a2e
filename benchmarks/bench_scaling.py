"""How the dense flow methods and the differencing pipeline scale with image size and video length.

    .venv/bin/python benchmarks/bench_scaling.py [--quick] [--repeat 3]

At 320x240, 640x480 and 1280x720 (``--quick``: 160x120, 320x240, 640x480):

- ``flow.lucas_kanade`` (window 15), ``flow.horn_schunck`` (100 iterations, one level) and
  ``flow.horn_schunck(levels="auto")`` on a translated photograph (``sequences.translation``);
- ``differencing.detect_motion`` (threshold 30, min_area 100) over a generated BGR video of
  ``--frames`` frames (three rectangles over pre-noised backgrounds, rendered one frame at a time);

the median and min time of ``--repeat`` runs after a warm-up, the time per megapixel (flat when the
cost is linear in the pixels), and the peak memory of one run: ``tracemalloc``'s peak (NumPy's
buffers) and the growth of the resident-set high-water mark (all allocations, OpenCV's included).
Then the pipeline at 640x480 over two video lengths: its time should grow with the length and its peak
memory should not.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

import _harness as harness
from motionlab.data import sequences
from motionlab.differencing import detect_motion
from motionlab.flow import horn_schunck, lucas_kanade

SIZES = [(240, 320), (480, 640), (720, 1280)]
QUICK_SIZES = [(120, 160), (240, 320), (480, 640)]


@functools.lru_cache(maxsize=4)
def _backgrounds(size) -> tuple[np.ndarray, ...]:
    height, width = size
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.integers(40, 200, (height, width), dtype=np.uint8), (9, 9), 3)
    return tuple(cv2.cvtColor(np.clip(texture + rng.normal(0, 5, (height, width)), 0, 255).astype(np.uint8),
                              cv2.COLOR_GRAY2BGR) for _ in range(7))


def video(size, n_frames: int):
    """``n_frames`` BGR frames of three moving rectangles, rendered one at a time (constant memory)."""
    height, width = size
    scenery = _backgrounds(size)
    objects = [((0.1, 0.1), (7, 2), (0.14, 0.1), (30, 30, 220)), ((0.5, 0.6), (-5, -1), (0.1, 0.25), (220, 80, 30)),
               ((0.8, 0.2), (-3, 4), (0.06, 0.08), (240, 240, 240))]
    for k in range(n_frames):
        frame = scenery[k % 7].copy()
        for (fx, fy), (vx, vy), (fw, fh), color in objects:
            w, h = int(fw * width), int(fh * height)
            x, y = int((fx * width + vx * k) % (width - w)), int((fy * height + vy * k) % (height - h))
            frame[y:y + h, x:x + w] = color
        yield frame


def pipeline(size, n_frames: int) -> int:
    boxes = 0
    for result in detect_motion(video(size, n_frames), thresh=30, min_area=100):
        boxes += len(result.boxes)
    return boxes


def flow_methods(pair) -> dict:
    f1, f2 = pair.frame1, pair.frame2
    return {"lucas_kanade (w=15)": lambda: lucas_kanade(f1, f2, 15),
            "horn_schunck (1 level, 100 it.)": lambda: horn_schunck(f1, f2),
            "horn_schunck (levels='auto')": lambda: horn_schunck(f1, f2, levels="auto")}


def rows(quick: bool = False, repeat: int | None = None, frames: int | None = None,
         lengths: tuple[int, int] | None = None) -> dict:
    """The scaling tables for ``benchmarks/run_all.py`` (REPORT.md)."""
    sizes = QUICK_SIZES if quick else SIZES
    repeat = repeat or (1 if quick else 2)
    frames = frames or (50 if quick else 100)
    short, long = lengths or ((100, 300) if quick else (200, 800))
    measured = {}  # (method, size) -> (Timing, memory)
    for size in sizes:
        pair = sequences.translation(size=size, shift=(0.5, 0.25))
        funcs = flow_methods(pair)
        funcs[f"detect_motion ({frames} frames)"] = functools.partial(pipeline, size, frames)
        _backgrounds(size)
        for name, func in funcs.items():
            timing, _ = harness.measure(func, repeat=repeat)
            measured[name, size] = (timing, harness.peak_memory(func))
        del pair, funcs
    names = list(dict.fromkeys(name for name, _ in measured))
    table_rows = []
    for name in names:
        base = None
        for size in sizes:
            timing, memory = measured[name, size]
            megapixels = size[0] * size[1] / 1e6
            per_frame = timing.median / frames if name.startswith("detect_motion") else timing.median
            per_mp = per_frame / megapixels
            base = base or per_mp
            table_rows.append((name, f"{size[1]}x{size[0]}", harness.ms(timing.median), harness.ms(timing.min),
                               f"{1e3 * per_mp:.1f}", f"{per_mp / base:.2f}", harness.mb(memory["traced"]),
                               harness.mb(memory["rss"])))
    table = (f"Time (median and min of {repeat} run(s) after a warm-up) and peak memory of one run; "
             f"ms per megapixel is per frame for detect_motion; 'vs smallest' near 1 means linear in the pixels:\n\n"
             + harness.md_table(["method", "size", "median ms", "min ms", "ms per MP", "vs smallest", "traced peak MB",
                                 "RSS growth MB"], table_rows, "llrrrrrr"))
    size = (480, 640)
    _backgrounds(size)
    pipeline(size, 20)  # warm-up
    memory = {n: harness.peak_memory(functools.partial(pipeline, size, n)) for n in (short, long)}
    timing = {n: harness.measure(functools.partial(pipeline, size, n), repeat=repeat)[0] for n in (short, long)}
    growth = memory[long]["traced"] - memory[short]["traced"]
    frame_bytes = size[0] * size[1] * 3
    lengths_table = ("detect_motion at 640x480 over two video lengths (frames rendered one at a time; one BGR frame "
                     f"= {frame_bytes / 1e6:.2f} MB; time: median of {repeat} run(s) after a warm-up, frame "
                     "generation included):\n\n" + harness.md_table(
                         ["frames", "median ms", "ms per frame", "traced peak MB", "RSS growth MB"],
                         [(n, harness.ms(timing[n].median), f"{1e3 * timing[n].median / n:.2f}", harness.mb(memory[n]["traced"]),
                           harness.mb(memory[n]["rss"])) for n in (short, long)]))
    targets = [harness.target("differencing pipeline memory flat with video length (unit 1, scaling)",
                              "traced peak grows by less than one frame",
                              f"{memory[short]['traced'] / 1e6:.2f} MB at {short} frames, "
                              f"{memory[long]['traced'] / 1e6:.2f} MB at {long} ({growth / 1e3:+.1f} kB)",
                              growth < frame_bytes)]
    worst = max(float(r[5]) for r in table_rows)
    notes = [f"Largest 'vs smallest' (time per pixel relative to the smallest size): {worst:.2f}. Above 1, the larger "
             "frames no longer fit the caches; below 1, fixed per-call costs dominate at the smallest size."]
    return harness.result(tables=[table, lengths_table], targets=targets, notes=notes)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [(("--repeat",), dict(type=int, default=None)),
                                         (("--frames",), dict(type=int, default=None)),
                                         (("--lengths",), dict(type=int, nargs=2, default=None))], argv)


if __name__ == "__main__":
    main()
