"""Make the tiny example class ``examples/submissions/`` from the course's own notebooks.

Run from the project folder: ``python examples/make_submissions.py``; then grade it with
``motionlab grade examples/submissions --out results``. Each student is one deliberate
situation built from ``solutions/00_getting_started.ipynb`` (the reference code) and
``notebooks/00_getting_started.ipynb`` (what students are handed):

- ``ada``: every exercise done: full marks;
- ``ben``: the student notebook handed back untouched: every check fails, "not implemented yet";
- ``cleo lee``: a correct ``to_gray`` whose check cell was deleted: the grader restores it, the
  row passes and says "tampered";
- ``dévi``: ``to_gray`` that calls ``cv2.cvtColor``, the function the exercise replaces: fail;
- ``eve``: a notebook cut off halfway (invalid JSON): an error row; and a ``notes.txt``, not graded;
- ``fay``: the answer key, ``solutions/00_getting_started.ipynb`` itself, handed in as a sanity
  check: full marks, its check cells matched by their content (it has no course metadata);
- ``gus``: every exercise done in a notebook that lost all its ``metadata.motionlab`` (copied into
  a fresh notebook, or saved by another editor): full marks, matched by content too.

The test suite grades this folder and checks every row against :func:`expected`, which
says what these faults imply, so it needs no stored copy of the grader's output.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import nbformat

from motionlab.grading import filled_in

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "examples" / "submissions"
NOTEBOOK = "00_getting_started.ipynb"
SHORTCUT = ('def to_gray(frame):\n    """Gray by calling OpenCV: the shortcut the check refuses."""\n'
            "    return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)")

STUDENTS = ("ada", "ben", "cleo lee", "dévi", "eve", "fay", "gus")


def expected(student: str, notebook: str, exercise: str) -> tuple:
    """(status, a text the message contains) that the student's fault implies for one row."""
    if notebook != NOTEBOOK:
        return "missing", f"no {notebook} in the submission"
    if student == "ada":
        return "pass", "cases passed"
    if student == "ben":
        return "fail", "not implemented yet"
    if student == "cleo lee":
        return "pass", "tampered: check cell deleted"
    if student == "dévi":
        return "fail", "your function calls cv2.cvtColor"
    if student == "eve":
        return "error", "not valid JSON"
    if student in ("fay", "gus"):
        return "pass", "cases passed"
    raise KeyError(student)


def make(out: Path = OUT, root: Path = ROOT) -> None:
    student_nb = nbformat.read(root / "notebooks" / NOTEBOOK, as_version=4)
    solution_nb = nbformat.read(root / "solutions" / NOTEBOOK, as_version=4)
    if out.exists():
        shutil.rmtree(out)

    def save(student, nb):
        (out / student).mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, out / student / NOTEBOOK)

    save("ada", filled_in(student_nb, solution_nb))
    save("ben", student_nb)
    deleted = filled_in(student_nb, solution_nb)
    deleted.cells = [c for c in deleted.cells if c.metadata.get("motionlab", {}).get("role") != "check"]
    save("cleo lee", deleted)
    save("dévi", filled_in(student_nb, solution_nb, {"to_gray": SHORTCUT}))
    text = nbformat.writes(filled_in(student_nb, solution_nb))
    (out / "eve").mkdir(parents=True)
    (out / "eve" / NOTEBOOK).write_text(text[: len(text) // 2], encoding="utf-8")
    (out / "eve" / "notes.txt").write_text("questions for the tutorial\n", encoding="utf-8")
    save("fay", solution_nb)
    stripped = filled_in(student_nb, solution_nb)
    stripped.metadata.pop("motionlab", None)
    for cell in stripped.cells:
        cell.metadata.pop("motionlab", None)
    save("gus", stripped)


if __name__ == "__main__":
    make(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
    print(f"wrote {OUT.relative_to(ROOT) if len(sys.argv) == 1 else sys.argv[1]}: {', '.join(STUDENTS)}")
