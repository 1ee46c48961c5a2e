"""The whole solution-notebook suite under strict nbval, timed (run by hand, not a test).

    .venv/bin/python benchmarks/bench_notebooks.py [--quick] [--repeat 1]

Runs exactly the README's command,

    pytest --nbval --nbval-current-env --nbval-sanitize-with tests/nbval-sanitize.cfg solutions/

(with ``-p no:cacheprovider`` and the Makefile's cell timeout), in a subprocess, and reports its
wall-clock time, the CPU time of the subprocess tree (``resource.getrusage(RUSAGE_CHILDREN)``),
the outcome counts, and each notebook's own time (the sum of its cells' times in pytest's JUnit
XML, kernel start-up included in the first cell). The course's budget is < 30 s per notebook on 2
cores. ``--quick`` runs only ``00_getting_started``. One run by default: the suite itself takes
minutes and is the slowest thing ``make bench`` does; a warm-up would double that for little.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

import _harness as harness

BUDGET_SECONDS = 30.0


def command(paths, junit: Path) -> list[str]:
    return [sys.executable, "-m", "pytest", "--nbval", "--nbval-current-env", "--nbval-sanitize-with",
            "tests/nbval-sanitize.cfg", "--nbval-cell-timeout", "120", "-p", "no:cacheprovider", "-q",
            f"--junitxml={junit}", *paths]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_suite(paths) -> dict:
    """One run: wall and CPU seconds, outcome counts, per-notebook seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        junit = Path(tmp) / "junit.xml"
        cpu, start = _children_cpu(), time.perf_counter()
        proc = subprocess.run(command(paths, junit), cwd=harness.ROOT, capture_output=True, text=True)
        wall, cpu = time.perf_counter() - start, _children_cpu() - cpu
        per_notebook, counts = defaultdict(float), defaultdict(int)
        if junit.is_file():
            for case in ET.parse(junit).getroot().iter("testcase"):
                where = f"{case.get('file', '')} {case.get('classname', '')} {case.get('name', '')}"
                match = re.search(r"(\d\d_\w+?)(?:\.ipynb|\b)", where)
                per_notebook[match.group(1) if match else "?"] += float(case.get("time", 0))
                outcome = "passed"
                for tag in ("failure", "error", "skipped"):
                    if case.find(tag) is not None:
                        outcome = {"failure": "failed", "error": "errors", "skipped": "skipped"}[tag]
                counts[outcome] += 1
    summary = (proc.stdout.strip().splitlines() or [""])[-1]
    return dict(wall=wall, cpu=cpu, returncode=proc.returncode, counts=dict(counts), summary=summary,
                per_notebook=dict(sorted(per_notebook.items())))


def rows(quick: bool = False, repeat: int = 1) -> dict:
    """The suite's time for ``benchmarks/run_all.py`` (REPORT.md)."""
    paths = ["solutions/00_getting_started.ipynb"] if quick else ["solutions/"]
    load = harness.load_average()
    runs = [run_suite(paths) for _ in range(max(1, repeat))]
    load = max(load[0], harness.load_average()[0]) if load else 0.0
    shared = load > 0.5 * (os.cpu_count() or 1)
    timing = harness.Timing([r["wall"] for r in runs])
    last = runs[-1]
    notebooks = sorted(p.stem for p in (harness.ROOT / "solutions").glob("[0-9][0-9]_*.ipynb"))
    what = "solutions/00_getting_started.ipynb (--quick)" if quick else f"solutions/ ({len(notebooks)} notebooks)"
    speed = [dict(comparison="solution notebooks under strict nbval", ours="pytest --nbval solutions/", peer="",
                  size=what, repeat=timing.repeat, peer_repeat=0, ours_min=timing.min, ours_median=timing.median,
                  peer_min=None, peer_median=None, speedup=None,
                  note=f"CPU {last['cpu']:.0f} s over {timing.repeat} run(s); pytest: {last['summary']}")]
    table_rows = [(name, f"{seconds:.1f}", "yes" if seconds < BUDGET_SECONDS else "**no**")
                  for name, seconds in last["per_notebook"].items()]
    table = (f"Each notebook under nbval ({what}; sum of its cells' times, kernel start included; wall clock on a "
             f"machine that may be shared):\n\n" + harness.md_table(["notebook", "seconds", f"< {BUDGET_SECONDS:.0f} s"],
                                                                    table_rows))
    slow = [name for name, seconds in last["per_notebook"].items() if seconds >= BUDGET_SECONDS]
    targets = [harness.target("every solution notebook executes in < 30 s on 2 cores (README)", "< 30 s each",
                              ", ".join(f"{n} {s:.1f} s" for n, s in last["per_notebook"].items()) or "no timings",
                              not slow and bool(last["per_notebook"]),
                              (f"over budget: {', '.join(slow)}" + (f" (wall clock on a shared machine, load average "
                                                              f"{load:.1f}: not the notebook's own CPU time)"
                                                              if shared else "")) if slow else ""),
               harness.target("solution notebooks pass strict nbval", "exit code 0",
                              f"exit code {last['returncode']}: {last['summary']}", last["returncode"] == 0)]
    return harness.result(speed, [table], targets)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [(("--repeat",), dict(type=int, default=1))], argv)


if __name__ == "__main__":
    main()
