"""``motionlab grade merge``: the results of shards 1/N ... N/N of one class combined into one gradebook."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .course import Check, CourseNotebook
from .judge import Row
from .report import GRADES_COLUMNS, RESULTS_FORMAT, Gradebook, write_results
from .shards import parse_shard

__all__ = ["merge"]


def _read_results(folder: Path) -> tuple:
    meta_path = folder / "results.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"results: {folder} has no results.json (is it a `motionlab grade` output?)")
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    if meta.get("format") != RESULTS_FORMAT:
        raise ValueError(f"results: {folder}/results.json is format {meta.get('format')!r}, expected {RESULTS_FORMAT}")
    with open(folder / "grades.csv", encoding="utf-8", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        if tuple(header) != GRADES_COLUMNS:
            raise ValueError(f"results: {folder}/grades.csv has columns {header}")
        rows = [Row(*values) for values in reader]
    return meta, rows


def merge(result_dirs, out) -> Gradebook:
    """Combine the results of the shards 1/N ... N/N of one class into one gradebook in ``out``."""
    result_dirs = [Path(d) for d in result_dirs]
    if not result_dirs:
        raise ValueError("results: give the shards' result folders")
    loaded = [(d, *_read_results(d)) for d in result_dirs]
    first = loaded[0][1]
    shards = []
    for folder, meta, _ in loaded:
        for key in ("course", "options", "ignored"):
            if meta[key] != first[key]:
                raise ValueError(f"results: {folder} was graded with a different {key} than {loaded[0][0]}")
        if meta.get("shard") is None:
            raise ValueError(f"results: {folder} is not a shard (graded without --shard)")
        shards.append(parse_shard(meta["shard"]))
    counts = {n for _, n in shards}
    if len(counts) != 1:
        raise ValueError(f"results: shards of different sizes: {sorted(f'{k}/{n}' for k, n in shards)}")
    total = counts.pop()
    given = sorted(k for k, _ in shards)
    if given != list(range(1, total + 1)):
        missing = sorted(set(range(1, total + 1)) - set(given))
        repeated = sorted({k for k in given if given.count(k) > 1})
        raise ValueError(f"results: need each shard 1/{total} ... {total}/{total} once; "
                         f"missing {missing or 'none'}, repeated {repeated or 'none'}")
    course_nbs = {name: CourseNotebook(name, tuple(Check(ex, pts, "", {}, ()) for ex, pts in checks))
                  for name, checks in first["course"]["notebooks"].items()}
    students, rows, logs = {}, [], {}
    for folder, meta, shard_rows in loaded:
        overlap = set(students) & set(meta["students"])
        if overlap:
            raise ValueError(f"results: {folder} grades students already in another shard: {sorted(overlap)[:3]}")
        students.update(meta["students"])
        rows += shard_rows
        for log in sorted((folder / "logs").glob("*/*.log")) if (folder / "logs").is_dir() else []:
            logs[(log.parent.name, log.stem + ".ipynb")] = log.read_text(encoding="utf-8")
    book = Gradebook(course=course_nbs, rows=rows, students=students, ignored=first["ignored"],
                     options=first["options"], shard=None, fingerprint=first["course"]["fingerprint"])
    write_results(Path(out), book, logs)
    return book
