"""Shared helpers of the benchmarks: timing, peak memory, the machine, subprocess isolation, tables.

Timing
    :func:`measure` runs a function once as a warm-up (first-touch allocations, caches,
    OpenCV's thread pool), then ``repeat`` times, and keeps every time;
    :func:`race` does the same for several contenders, interleaving their runs so that a
    change of load on a shared machine hits all of them alike. A :class:`Timing` gives the
    min and the median.

Memory
    :func:`peak_memory` reports two figures for one run: the peak of the allocations
    Python sees (``tracemalloc``: NumPy's buffers are traced, OpenCV's internal ones are
    not) and the growth of the process's resident set high-water mark (``VmHWM`` in
    ``/proc/self/status``, reset beforehand through ``/proc/self/clear_refs`` after handing
    freed heap memory back with glibc's ``malloc_trim``; Linux only, ``None`` elsewhere). Run
    it in a fresh process (:func:`run_isolated`) so that what earlier benchmarks left behind
    does not count.

Each benchmark module has one shape: ``rows(quick=False, **options) -> dict`` first, with the
keys ``speed`` (rows made by :func:`speed_row`), ``tables`` (markdown blocks), ``targets`` (made
by :func:`target`) and ``notes``, which ``run_all.py`` calls in a subprocess of its own; then
``main(argv=None)``, which is :func:`command_line` on ``rows`` (parse the options, run, print
with :func:`print_result`). The modules import this one as ``harness``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import tracemalloc
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Callable

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


# --------------------------------------------------------------------------- timing


@dataclass
class Timing:
    """Wall-clock seconds of repeated runs (the warm-up excluded)."""

    times: list[float] = field(default_factory=list)

    @property
    def min(self) -> float:
        return float(np.min(self.times))

    @property
    def median(self) -> float:
        return float(np.median(self.times))

    @property
    def repeat(self) -> int:
        return len(self.times)


def _once(func: Callable):
    start = time.perf_counter()
    result = func()
    return time.perf_counter() - start, result


def measure(func: Callable, repeat: int = 5, warmup: int | Callable = 1):
    """``(Timing, last result)`` of ``repeat`` runs of ``func()`` after a warm-up.

    ``warmup`` is a number of untimed runs of ``func``, or a cheaper callable to run once
    instead (for example the same computation on a short input).
    """
    if callable(warmup):
        warmup()
    else:
        for _ in range(warmup):
            func()
    timing, result = Timing(), None
    for _ in range(max(1, repeat)):
        seconds, result = _once(func)
        timing.times.append(seconds)
    return timing, result


def race(contenders: dict[str, Callable], repeat: int = 5, warmup: int = 1):
    """``({name: Timing}, {name: last result})``: the contenders' runs interleaved, round by round."""
    for _ in range(warmup):
        for func in contenders.values():
            func()
    timings = {name: Timing() for name in contenders}
    results = {}
    for _ in range(max(1, repeat)):
        for name, func in contenders.items():
            seconds, results[name] = _once(func)
            timings[name].times.append(seconds)
    return timings, results


def speed_row(comparison: str, ours: str, ours_timing: Timing, peer: str, peer_timing: Timing, size: str,
              note: str = "") -> dict:
    """One speed row. ``speedup`` = peer median / our median (> 1: ours is faster)."""
    return dict(comparison=comparison, ours=ours, peer=peer, size=size, repeat=ours_timing.repeat,
                peer_repeat=peer_timing.repeat, ours_min=ours_timing.min, ours_median=ours_timing.median,
                peer_min=peer_timing.min, peer_median=peer_timing.median,
                speedup=peer_timing.median / ours_timing.median, note=note)


def target(name: str, goal: str, measured: str, met: bool | None, why: str = "") -> dict:
    """A target of a unit issue: met True/False, or None when it could not be measured."""
    return dict(name=name, goal=goal, measured=measured, met=None if met is None else bool(met), why=why)


def result(speed=(), tables=(), targets=(), notes=()) -> dict:
    return dict(speed=list(speed), tables=list(tables), targets=list(targets), notes=list(notes))


# --------------------------------------------------------------------------- memory


def print_result(out: dict) -> None:
    """Print a benchmark's speed rows, tables, target verdicts and notes (a script's own command-line output)."""
    if out["speed"]:
        print(md_table(["comparison", "ours", "peer", "size", "ours median ms", "peer median ms", "speed-up"],
                       [(r["comparison"], r["ours"], r["peer"], r["size"], ms(r.get("ours_median")),
                         ms(r.get("peer_median")), "–" if r.get("speedup") is None else f"{r['speedup']:.2f}x")
                        for r in out["speed"]], "llllrrr"))
    if out["tables"]:
        print("\n" + "\n\n".join(out["tables"]))
    for t in out["targets"]:
        verdict = "n/a" if t["met"] is None else "met" if t["met"] else "not met"
        print(f"\n{t['name']}: {t['measured']} -> {verdict}")
    for note in out["notes"]:
        print(f"\nNote: {note}")


def command_line(rows: Callable, doc: str, options=(), argv=None) -> dict:
    """A benchmark's ``main``: parse ``--quick`` and ``options``, call ``rows(**arguments)``, print the result.

    ``options`` are ``(flags, argparse keywords)`` pairs; each option's ``dest`` must be a keyword of
    ``rows``. Returns the result.
    """
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small inputs and few repetitions (a check of the "
                        "machinery; its figures are not the report's)")
    for flags, keywords in options:
        parser.add_argument(*flags, **keywords)
    out = rows(**vars(parser.parse_args(argv)))
    print_result(out)
    return out


def _status_kb(key: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _reset_high_water_mark() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")  # Linux >= 4.0: VmHWM := VmRSS
        return True
    except OSError:
        return False


def _trim_heap() -> None:
    """Give freed heap memory back to the OS (glibc), so that the next run's pages count as new."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def peak_memory(func: Callable) -> dict:
    """Peak memory of one call of ``func()``, in bytes: ``traced`` (tracemalloc) and ``rss`` (VmHWM growth).

    Both come from the same run (tracemalloc's own bookkeeping, a few dozen bytes per live
    block, is in ``rss`` too). ``rss`` is None where the high-water mark cannot be reset (not Linux).
    """
    gc.collect()
    _trim_heap()
    reset = _reset_high_water_mark()
    before = _status_kb("VmRSS") if reset else None
    tracemalloc.start()
    try:
        func()
        _, traced = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    after = _status_kb("VmHWM") if reset else None
    rss = None if before is None or after is None else max(0, after - before) * 1024
    return dict(traced=int(traced), rss=rss)


# --------------------------------------------------------------------------- isolation


def run_isolated(module: str, function: str = "rows", kwargs: dict | None = None, timeout: float = 900) -> dict:
    """Call ``benchmarks/<module>.py``'s ``function(**kwargs)`` in a fresh Python and return its JSON result.

    A failure comes back as ``{"error": ...}`` (the stderr's tail), so that one broken
    benchmark does not stop the others.
    """
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        code = ("import json, sys; sys.path.insert(0, {here!r}); import {module} as m; "
                "r = m.{function}(**json.loads({kwargs!r})); "
                "open({out!r}, 'w').write(json.dumps(r, default=float))").format(
            here=str(HERE), module=module, function=function, kwargs=json.dumps(kwargs or {}), out=str(out))
        start = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            return dict(error=f"timed out after {timeout:.0f} s", seconds=time.perf_counter() - start)
        seconds = time.perf_counter() - start
        if proc.returncode != 0 or not out.is_file():
            tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
            return dict(error=f"exit code {proc.returncode}\n{tail}", seconds=seconds)
        data = json.loads(out.read_text())
        data["seconds"] = seconds
        return data


# --------------------------------------------------------------------------- the machine


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return None


def _os_name() -> str:
    try:
        for line in Path("/etc/os-release").read_text().splitlines():
            if line.startswith("PRETTY_NAME="):
                return f"{line.split('=', 1)[1].strip(chr(34))}, {platform.system()} {platform.release()}"
    except OSError:
        pass
    return platform.platform()


def load_average() -> tuple[float, float, float] | None:
    try:
        return os.getloadavg()
    except OSError:
        return None


def machine() -> dict:
    import cv2

    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return dict(cpu=_cpu_model(), cores=os.cpu_count(), usable_cores=usable, memory_gib=_memory_gib(),
                os=_os_name(), python=platform.python_version(), cv2_threads=cv2.getNumThreads())


PACKAGES = ["motionlab", "numpy", "scipy", "opencv-python-headless", "scikit-image", "filterpy", "matplotlib",
            "pytest", "nbval", "nbclient"]


def versions() -> dict:
    found = {}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        commit = ""
    found["motionlab commit"] = commit or "unknown"
    return found


# --------------------------------------------------------------------------- formatting


def md_table(headers, rows, align=None) -> str:
    """A GitHub markdown table; ``align`` is a string of 'l'/'r' per column (default: first left, rest right)."""
    align = align or "l" + "r" * (len(headers) - 1)
    rule = ["---:" if a == "r" else "---" for a in align]
    lines = ["| " + " | ".join(headers) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def ms(seconds: float | None) -> str:
    if seconds is None or not np.isfinite(seconds):
        return "–"
    return f"{seconds * 1e3:.1f}" if seconds < 10 else f"{seconds * 1e3:.0f}"


def mb(n_bytes: float | None) -> str:
    return "–" if n_bytes is None else f"{n_bytes / 1e6:.1f}"
