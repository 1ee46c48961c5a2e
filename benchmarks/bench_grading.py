"""Benchmark (not a test): ``motionlab grade`` on 20 full submissions, --jobs 1 against --jobs 2.

A full submission is the course's student notebook with every exercise filled in from
``solutions/``; the script grades the class twice and prints both times, their ratio
(target: --jobs 2 at least 1.6x faster on 2 cores), the CPU count and the load average
before and after (other work on the machine makes the ratio meaningless), and checks that
both gradebooks are identical and at full marks. The CPU seconds of the grading processes
(kernels included) are printed too: they do not depend on other work on the machine.

    python benchmarks/bench_grading.py                          # every notebook in solutions/
    python benchmarks/bench_grading.py --notebooks 00_getting_started.ipynb --students 20
    python benchmarks/bench_grading.py --notebooks 00_getting_started.ipynb --students 8 --sandbox   # under bwrap
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import nbformat

from motionlab import grading

ROOT = Path(__file__).resolve().parents[1]


def solved(name: str):
    return grading.filled_in(nbformat.read(ROOT / "notebooks" / name, as_version=4),
                             nbformat.read(ROOT / "solutions" / name, as_version=4))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--students", type=int, default=20)
    parser.add_argument("--notebooks", default=None, help="comma-separated names (default: every solution notebook)")
    parser.add_argument("--timeout", type=float, default=300)
    parser.add_argument("--sandbox", action="store_true", help="grade under bubblewrap (motionlab grade --sandbox)")
    args = parser.parse_args(argv)
    names = (args.notebooks.split(",") if args.notebooks
             else [p.name for p in sorted((ROOT / "solutions").glob("[0-9][0-9]_*.ipynb"))])
    with tempfile.TemporaryDirectory(prefix="bench-grading-") as tmp:
        tmp = Path(tmp)
        for name in names:
            nb = solved(name)
            for i in range(args.students):
                (tmp / "class" / f"student {i:02d}").mkdir(parents=True, exist_ok=True)
                nbformat.write(nb, tmp / "class" / f"student {i:02d}" / name)
        print(f"{args.students} full submissions of {', '.join(names)}; {os.cpu_count()} CPUs"
              + ("; under --sandbox" if args.sandbox else ""), flush=True)
        seconds = {}
        for jobs in (1, 2):
            load = os.getloadavg()[0]
            cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            grading.grade(tmp / "class", tmp / f"jobs{jobs}", jobs=jobs, timeout=args.timeout, notebooks=names,
                          progress=False, echo=None, sandbox=args.sandbox)
            seconds[jobs] = time.perf_counter() - start
            used = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu_seconds = used.ru_utime + used.ru_stime - cpu.ru_utime - cpu.ru_stime
            cpu_text = ("CPU not counted (getrusage does not see the processes under bwrap)" if args.sandbox
                        else f"{cpu_seconds:7.1f} s CPU of the graders' processes")
            print(f"--jobs {jobs}: {seconds[jobs]:7.1f} s wall, {cpu_text} "
                  f"(1-min load average before {load:.1f}, after {os.getloadavg()[0]:.1f})", flush=True)
        same = all((tmp / "jobs1" / f).read_bytes() == (tmp / "jobs2" / f).read_bytes()
                   for f in ("grades.csv", "summary.csv"))
        statuses = set()
        for jobs in (1, 2):
            with open(tmp / f"jobs{jobs}" / "grades.csv", encoding="utf-8", newline="") as handle:
                statuses |= {row["status"] for row in csv.DictReader(handle)}
        print(f"speed-up --jobs 2 / --jobs 1: {seconds[1] / seconds[2]:.2f}x (target >= 1.6x on 2 idle cores)")
        print(f"identical gradebooks: {same}; statuses: {sorted(statuses)}")
        if not same:
            rows = [set((tmp / f"jobs{j}" / "grades.csv").read_text(encoding="utf-8").splitlines()) for j in (1, 2)]
            for line in sorted(rows[0] ^ rows[1]):
                print(("  only --jobs 1: " if line in rows[0] else "  only --jobs 2: ") + line[:300])
    return 0 if same and statuses == {"pass"} else 1


if __name__ == "__main__":
    sys.exit(main())
