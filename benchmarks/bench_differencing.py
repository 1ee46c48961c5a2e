"""detect_motion on a 640x480 video of >= 1000 frames against the notes' plain OpenCV loop.

Run by hand (not a timed test):  python benchmarks/bench_differencing.py [--quick] [--frames 1000] [--repeat 3]

Both contenders read the same generated video in the same process: a generator that
renders each 640x480 BGR frame on the fly (three rectangles moving over one of seven
pre-noised backgrounds), so the benchmark itself holds no video in memory. The plain loop
is the notes' listing with its problems fixed (each frame converted to gray once, no
drawing, no window): cv2.cvtColor, cv2.absdiff, cv2.threshold, cv2.findContours,
cv2.contourArea > min_area, cv2.boundingRect. ``motionlab.differencing.detect_motion``
does the same steps (with cv2.absdiff and cv2.threshold inside, which give the same masks as the
course's NumPy ``frame_difference`` and ``threshold_mask``), validates every frame and sorts the
boxes. The script checks that both find the same boxes, then prints:

- the median time of each over ``--repeat`` interleaved runs (frame generation included) and
  the same net of the generator's own time, with the ratio plain / ours (target >= 0.8);
- the peak memory traced by ``tracemalloc`` while streaming two video lengths (after a
  warm-up), which should not grow with the length.
"""

from __future__ import annotations

import functools
import time
import tracemalloc

import cv2
import numpy as np

import _harness as harness
from motionlab.differencing import detect_motion

HEIGHT, WIDTH = 480, 640
THRESH, MIN_AREA = 30, 100


@functools.lru_cache(maxsize=1)
def backgrounds(seed: int = 0) -> tuple[np.ndarray, ...]:
    """Seven pre-noised BGR backgrounds, made once (outside the memory measurements)."""
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.integers(40, 200, (HEIGHT, WIDTH), dtype=np.uint8), (9, 9), 3)
    noisy = []
    for _ in range(7):  # sensor noise: consecutive frames differ by a few grey levels, rarely above THRESH
        noise = rng.normal(0, 5, (HEIGHT, WIDTH))
        noisy.append(cv2.cvtColor(np.clip(texture + noise, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR))
    return tuple(noisy)


def video(n_frames: int, seed: int = 0):
    """Yield ``n_frames`` BGR frames, rendered one at a time (constant memory)."""
    scenery = backgrounds(seed)
    objects = [((60, 40), (7, 2), (90, 50), (30, 30, 220)), ((300, 300), (-5, -1), (60, 120), (220, 80, 30)),
               ((500, 100), (-3, 4), (40, 40), (240, 240, 240))]
    for k in range(n_frames):
        frame = scenery[k % 7].copy()
        for (x0, y0), (vx, vy), (w, h), color in objects:
            x = int((x0 + vx * k) % (WIDTH - w))
            y = int((y0 + vy * k) % (HEIGHT - h))
            frame[y:y + h, x:x + w] = color
        yield frame


def plain_loop(frames):
    """The notes' loop, fixed: one gray conversion per frame, no drawing, no window."""
    previous = None
    for frame in frames:
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        if previous is not None:
            diff = cv2.absdiff(previous, gray)
            _, threshold = cv2.threshold(diff, THRESH, 255, cv2.THRESH_BINARY)
            contours, _ = cv2.findContours(threshold, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            yield [cv2.boundingRect(c) for c in contours if cv2.contourArea(c) > MIN_AREA]
        previous = gray


def ours(frames):
    for result in detect_motion(frames, thresh=THRESH, min_area=MIN_AREA):
        yield result.boxes


def generator_only(frames):
    for frame in frames:
        yield frame


CONTENDERS = {"frame generator alone": generator_only, "plain OpenCV loop": plain_loop,
              "motionlab detect_motion": ours}


def seconds(pipeline, n_frames: int) -> float:
    """Wall-clock seconds to run ``pipeline`` over a generated video."""
    start = time.perf_counter()
    for _ in pipeline(video(n_frames)):
        pass
    return time.perf_counter() - start


def peak_bytes(pipeline, n_frames: int) -> int:
    tracemalloc.start()
    for _ in pipeline(video(n_frames)):
        pass
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def rows(quick: bool = False, frames: int | None = None, repeat: int | None = None,
         memory_frames: tuple[int, int] | None = None, threads: int | None = None) -> dict:
    """The race and the memory runs, as rows for ``benchmarks/run_all.py`` (REPORT.md)."""
    if threads is not None:
        cv2.setNumThreads(threads)

    frames = frames or (300 if quick else 1000)
    repeat = repeat or (2 if quick else 3)
    short, long = memory_frames or ((100, 400) if quick else (250, 1000))
    for k, (a, b) in enumerate(zip(plain_loop(video(100)), ours(video(100)))):
        assert sorted(a) == sorted(b), f"frame {k + 1}: {sorted(a)} != {sorted(b)}"
    backgrounds()
    for pipeline in CONTENDERS.values():  # warm-up on a short video
        seconds(pipeline, 20)
    contenders = {name: functools.partial(seconds, pipeline, frames) for name, pipeline in CONTENDERS.items()}
    timings, _ = harness.race(contenders, repeat=repeat, warmup=0)
    # net figures round by round: each round's generator time is taken off that round's runs
    generation = timings["frame generator alone"].times
    net = {name: harness.Timing([t - g for t, g in zip(timings[name].times, generation)])
           for name in ("plain OpenCV loop", "motionlab detect_motion")}
    size = f"640x480 BGR, {frames} frames"
    speed = [harness.speed_row("frame differencing pipeline vs the notes' loop (end to end)", "detect_motion",
                               timings["motionlab detect_motion"], "notes' OpenCV loop (fixed)",
                               timings["plain OpenCV loop"], size, "frame generation included"),
             harness.speed_row("frame differencing pipeline vs the notes' loop (net)", "detect_motion",
                               net["motionlab detect_motion"], "notes' OpenCV loop (fixed)", net["plain OpenCV loop"],
                               size, f"net of the frame generator's {1e3 * np.median(generation) / frames:.2f} ms/frame")]
    memory = []
    for name, pipeline in CONTENDERS.items():
        peak_bytes(pipeline, 50)  # warm-up: one-time allocations and Python's free lists
        memory.append((name, peak_bytes(pipeline, short), peak_bytes(pipeline, long)))
    frame_mb = HEIGHT * WIDTH * 3 / 1e6
    table = ("Peak memory traced by tracemalloc while streaming (after a warm-up; one 640x480 BGR frame = "
             f"{frame_mb:.2f} MB):\n\n" + harness.md_table(
                 ["contender", f"{short} frames (MB)", f"{long} frames (MB)", "growth (kB)"],
                 [(n, harness.mb(a), harness.mb(b), f"{(b - a) / 1e3:+.1f}") for n, a, b in memory]))
    ratio = speed[1]["speedup"]
    _, a, b = memory[-1]
    flat = b - a < HEIGHT * WIDTH * 3
    targets = [harness.target("detect_motion vs the notes' loop (unit 1)", "fps ratio ours / loop >= 0.8",
                              f"{ratio:.2f} net of frame generation, {speed[0]['speedup']:.2f} end to end", ratio >= 0.8,
                              "" if ratio >= 0.8 else "detect_motion validates each frame and sorts its boxes; "
                              "the loop does neither"),
                harness.target("detect_motion memory flat with video length (unit 1)",
                               "peak grows by less than one frame", f"{a / 1e6:.2f} MB at {short} frames, "
                               f"{b / 1e6:.2f} MB at {long} frames ({(b - a) / 1e3:+.1f} kB)", flat)]
    return harness.result(speed, [table], targets)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [
        (("--frames",), dict(type=int, default=None, help="video length for the speed runs (>= 1000)")),
        (("--repeat",), dict(type=int, default=None)),
        (("--memory-frames",), dict(type=int, nargs=2, default=None, help="the two video lengths of the memory runs")),
        (("--threads",), dict(type=int, default=None, help="cv2.setNumThreads (default: OpenCV's choice)"))], argv)


if __name__ == "__main__":
    main()
