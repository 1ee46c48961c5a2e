"""The grader's stages one by one, without nbval: reading, identifying, restoring check cells,
cleaning, indexing; the judge's rules on given cell records; shards from Slurm's variables;
the sandbox's command line. Each test builds its notebook in memory from the tiny course of
test_grading.py (made by the real generator), so no kernel starts.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import nbformat
import pytest

from motionlab import course as course_tool
from motionlab import grading
from motionlab.grading import judge, runner, shards, stages
from motionlab.grading.course import is_check_time_limit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_grading import ALPHA, BETA, DOUBLE, Course, _code, check_cell, exercise_cell  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return Course(tmp_path_factory.mktemp("course"))


@pytest.fixture(scope="module")
def course(tiny):
    return grading.load_course(tiny.notebooks)


def strip_metadata(nb):
    """The notebook with every metadata.motionlab gone, as another editor or a fresh notebook leaves it."""
    nb = nbformat.reads(nbformat.writes(nb), as_version=4)
    nb.metadata.pop("motionlab", None)
    for cell in nb.cells:
        cell.metadata.pop("motionlab", None)
    return nb


def submission(course, nb, name=ALPHA, tmp_path=None):
    """A Submission with ``nb`` already read (the read stage is tested on files below)."""
    sub = stages.Submission(Path(name), course[name], course)
    sub.notebook = nbformat.reads(nbformat.writes(nb), as_version=4)
    return sub


def prepared(course, nb, name=ALPHA):
    sub = submission(course, nb, name)
    for stage in stages.PREPARE[1:]:
        if sub.error is None:
            stage(sub)
    return sub


# --------------------------------------------------------------------------- read

def test_read_gives_the_notebook_and_refuses_a_link(tiny, tmp_path, course):
    nbformat.write(tiny.solved(ALPHA), tmp_path / ALPHA)
    sub = stages.Submission(tmp_path / ALPHA, course[ALPHA], course)
    stages.read(sub)
    assert sub.error is None and [c.cell_type for c in sub.notebook.cells][:2] == ["markdown", "code"]
    (tmp_path / "link").mkdir()
    (tmp_path / "link" / ALPHA).symlink_to(tmp_path / ALPHA)
    sub = stages.Submission(tmp_path / "link" / ALPHA, course[ALPHA], course)
    stages.read(sub)
    assert sub.error == "the file is a symbolic link; submit the notebook file itself"


# --------------------------------------------------------------------------- identify

def test_identify_by_metadata(tiny, course):
    sub = submission(course, tiny.solved(ALPHA))
    stages.identify(sub)
    assert (sub.error, sub.matched_by, sub.notes) == (None, "metadata", [])


def test_identify_by_content_when_the_metadata_is_gone(tiny, course):
    sub = submission(course, strip_metadata(tiny.solved(ALPHA)))
    stages.identify(sub)
    assert (sub.error, sub.matched_by) == (None, "content")
    assert sub.notes == ["course metadata missing; check cells matched by their content"]


def test_identify_by_an_exercise_def_alone(tiny, course):
    nb = strip_metadata(tiny.solved(ALPHA))
    nb.cells = [c for c in nb.cells if course_tool.check_name(c.source) is None]  # every check cell deleted
    sub = submission(course, nb)
    stages.identify(sub)
    assert (sub.error, sub.matched_by) == (None, "content")


def test_metadata_naming_no_course_notebook_falls_back_to_content(tiny, course):
    nb = tiny.solved(ALPHA)
    nb.metadata["motionlab"]["notebook"] = "01_alpha_old.ipynb"
    sub = submission(course, nb)
    stages.identify(sub)
    assert sub.error is None and sub.matched_by == "content"
    assert sub.notes == ["course metadata names no course notebook ('01_alpha_old.ipynb'); check cells matched by "
                         "their content"]


@pytest.mark.parametrize("case, expected", [
    ("another course", "a notebook of another course ('other'), not motionlab"),
    ("renamed, with metadata", f"this is the course's '{BETA}', saved under the name '{ALPHA}'"),
    ("renamed, without metadata", f"this is the course's '{BETA}' (by its check cells), saved under the name '{ALPHA}'"),
    ("no course check", "not a motionlab notebook: it has no metadata.motionlab and none of 01_alpha.ipynb's check "
                        "cells (checks.double(...), checks.negate(...))"),
    ("an R kernel, without metadata", "wrong kernel: the notebook asks for kernel 'ir' (R)"),
])
def test_only_a_notebook_of_no_course_check_or_another_course_is_an_error(tiny, course, case, expected):
    if case == "another course":
        nb = tiny.solved(ALPHA)
        nb.metadata["motionlab"]["course"] = "other"
    elif case == "renamed, with metadata":
        nb = tiny.solved(BETA)
    elif case == "renamed, without metadata":
        nb = strip_metadata(tiny.solved(BETA))
    elif case == "no course check":
        nb = nbformat.v4.new_notebook()
        nb.cells = [_code("print('hello from another course')"), _code("def double_it(x):\n    return 2 * x")]
    else:
        nb = strip_metadata(tiny.solved(ALPHA))
        nb.metadata["kernelspec"] = {"name": "ir", "language": "R"}
    sub = submission(course, nb)
    stages.identify(sub)
    assert sub.error is not None and sub.error.startswith(expected), sub.error


# --------------------------------------------------------------------------- restore_checks

def changes(sub):
    return [(c.exercise, c.what, c.old, c.new) for c in sub.changes]


def test_the_answer_key_needs_no_restoring(tiny, course):
    """The course's own solution notebook (no course metadata, checks with only their points) as handed in."""
    sub = prepared(course, nbformat.read(tiny.solutions / ALPHA, as_version=4))
    assert sub.error is None and sub.changes == [] and sub.matched_by == "content"
    assert sub.check_cells == {"double": 2, "negate": 4}
    restored = check_cell(sub.notebook, "double")
    assert restored.metadata["motionlab"] == course[ALPHA].checks[0].metadata  # the course's identity, points 2


def test_a_stripped_correct_notebook_is_restored_unchanged(tiny, course):
    sub = prepared(course, strip_metadata(tiny.solved(ALPHA)))
    assert sub.changes == [] and sub.check_cells == {"double": 2, "negate": 4}
    assert [c.source for c in sub.notebook.cells] == [c.source for c in tiny.solved(ALPHA).cells]


@pytest.mark.parametrize("with_metadata", [True, False], ids=["with metadata", "without metadata"])
def test_changed_check_cells_are_typed_records(tiny, course, with_metadata):
    nb = tiny.solved(ALPHA)
    check_cell(nb, "double").source = "pass"
    negate = check_cell(nb, "negate")
    index = nb.cells.index(negate)
    markdown = nbformat.v4.new_markdown_cell(negate.source)
    markdown.metadata = negate.metadata
    nb.cells[index] = markdown
    nb.cells.insert(1, nbformat.v4.new_markdown_cell("a cell the student added"))
    if not with_metadata:
        nb = strip_metadata(nb)
        # without metadata an edited check is found by its call only: `pass` no longer names it
        check_cell_source = "checks.double(lambda x: 2 * x)"
        next(c for c in nb.cells if c.source == "pass").source = check_cell_source
    sub = prepared(course, nb)
    double, negate_check = course[ALPHA].checks
    edited_from = "pass" if with_metadata else "checks.double(lambda x: 2 * x)"
    assert changes(sub) == [("double", "edited", edited_from, double.source),
                            ("negate", "converted", "markdown", "code")]
    assert sub.tampered == {"double": "check cell edited", "negate": "check cell turned into a markdown cell"}
    code = [c.source for c in sub.notebook.cells if c.cell_type == "code"]
    assert code[sub.check_cells["double"]] == double.source and code[sub.check_cells["negate"]] == negate_check.source
    assert "a cell the student added" in [c.source for c in sub.notebook.cells]


@pytest.mark.parametrize("with_metadata", [True, False], ids=["with metadata", "without metadata"])
def test_deleted_check_cells_go_back_after_their_exercise(tiny, course, with_metadata):
    nb = tiny.solved(ALPHA)
    nb.cells = [c for c in nb.cells if course_tool.check_name(c.source) is None]
    nb = nb if with_metadata else strip_metadata(nb)
    sub = prepared(course, nb)
    assert [(e, what) for e, what, _, _ in changes(sub)] == [("double", "deleted"), ("negate", "deleted")]
    code = [c.source for c in sub.notebook.cells if c.cell_type == "code"]
    assert code[1].startswith("def double") and code[2] == "checks.double(double)"
    assert code[3].startswith("def negate") and code[4] == "checks.negate(negate)"


def test_identity_lost_and_source_edited_in_a_notebook_that_kept_its_metadata(tiny, course):
    nb = tiny.solved(ALPHA)
    cell = check_cell(nb, "double")
    cell.metadata = {}
    cell.source = "checks.double(lambda x: 2 * x)"
    sub = prepared(course, nb)
    assert sub.tampered == {"double": "check cell edited (and its identity metadata removed)"}


def test_an_edit_that_rewrote_the_identity_too_is_outdated_and_tags_are_recorded(tiny, course):
    nb = tiny.solved(ALPHA)
    cell = check_cell(nb, "double")
    cell.source = "checks.double(double)  # mine"
    cell.metadata["motionlab"]["source_sha256"] = course_tool.source_hash(cell.source)
    cell.metadata["tags"] = ["check", "nbval-skip"]
    sub = prepared(course, nb)
    assert [c.what for c in sub.changes] == ["outdated", "tagged"]
    assert sub.changes[1].old == "nbval-skip" and sub.changes[1].new == "check"
    assert "nbval-skip" not in check_cell(sub.notebook, "double").metadata["tags"]


def test_a_change_record_refuses_an_unknown_kind():
    with pytest.raises(ValueError, match="what: expected one of converted, edited"):
        stages.Change("double", "rewritten", "", "")


# --------------------------------------------------------------------------- clear_outputs, dedupe_ids, index_checks

def test_clear_outputs_and_dedupe_ids(tiny, course):
    nb = tiny.solved(ALPHA)
    cell = exercise_cell(nb, "double")
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="old output")]
    cell.execution_count = 7
    for c in nb.cells:
        c["id"] = "same"
    nb.cells[0]["id"] = "not valid!"
    sub = stages.Submission(Path(ALPHA), course[ALPHA], course, notebook=nb)  # as read: nbformat would fix the ids
    stages.clear_outputs(sub)
    stages.dedupe_ids(sub)
    assert all(c.outputs == [] and c.execution_count is None for c in sub.notebook.cells if c.cell_type == "code")
    ids = [c["id"] for c in sub.notebook.cells]
    assert len(set(ids)) == len(ids) and ids[0] == "motionlab-cell-0" and ids[1] == "same"
    nbformat.validate(sub.notebook)


def test_index_checks_counts_code_cells_only(tiny, course):
    nb = tiny.solved(ALPHA)
    nb.cells[1:1] = [nbformat.v4.new_markdown_cell("note"), _code("x = 1")]
    sub = prepared(course, nb)
    assert sub.check_cells == {"double": 3, "negate": 5}


# --------------------------------------------------------------------------- the judge

OPTIONS = runner.Options(timeout=5, notebook_timeout=45, memory_mb=3000)


def judged(nb_cells, records, over_time=False):
    """The rows judge.notebook_rows makes for the tiny course's 01_alpha from given nbval records."""
    nb = nbformat.v4.new_notebook()
    nb.cells = nb_cells
    sub = stages.Submission(Path(ALPHA), None)
    sub.notebook = nb
    code = [c for c in nb_cells if c.cell_type == "code"]
    sub.check_cells = {course_tool.check_name(c.source): i for i, c in enumerate(code) if course_tool.check_name(c.source)}
    run = SimpleNamespace(records=records, over_time=over_time, returncode=1, log="")
    course_nb = grading.CourseNotebook(ALPHA, tuple(grading.Check(e, 1, "", {}, ()) for e in sub.check_cells))
    return [(r.status, r.message) for r in judge.notebook_rows("s", course_nb, sub, run, OPTIONS)]


HANGING = [_code("import math"), _code("while True:\n    pass"), _code(DOUBLE), _code("checks.double(double)"),
           _code("def negate(x):\n    return x"), _code("checks.negate(negate)")]


def test_a_pass_after_an_interrupted_cell_is_a_pass_that_names_the_cell():
    rows = judged(HANGING, [{"cell": 0, "kind": "pass"}, {"cell": 1, "kind": "timeout", "stalled": False, "stopped": False},
                            {"cell": 2, "kind": "pass"}, {"cell": 3, "kind": "pass", "stdout": "double: 3 cases passed"},
                            {"cell": 4, "kind": "pass"},
                            {"cell": 5, "kind": "raised", "ename": "CheckFailure", "evalue": "negate: case 'x=1': expected -1, got 1"}])
    note = "code cell 1 (`while True:`) ran past 5 s and was interrupted"
    assert rows[0] == ("pass", f"double: 3 cases passed (note: {note}; the cells after it ran on)")
    assert rows[1] == ("timeout", f"{note} before this check; then the check failed: negate: case 'x=1': expected -1, got 1")


def test_a_cell_that_could_not_be_interrupted_times_out_every_check_after_it():
    rows = judged(HANGING, [{"cell": 0, "kind": "pass"}, {"cell": 1, "kind": "timeout", "stalled": False, "stopped": True},
                            *({"cell": c, "kind": "dead", "message": "the kernel process ended"} for c in (2, 3, 4, 5))])
    assert rows == [("timeout", "code cell 1 (`while True:`) ran past 5 s and could not be interrupted; the kernel was "
                                "stopped, so this check could not run")] * 2


def test_the_checks_own_time_limit_is_a_timeout_and_a_death_an_error():
    from motionlab.checks._core import TIME_LIMIT

    message = "double: " + TIME_LIMIT.format(label="x=1", seconds=2.0) + ". Look for a loop."
    assert is_check_time_limit(message) and not is_check_time_limit("double: case 'x=1': expected 2, got 3")
    rows = judged(HANGING, [{"cell": 3, "kind": "raised", "ename": "CheckFailure", "evalue": message},
                            {"cell": 4, "kind": "died", "message": "the kernel was killed by SIGSEGV"},
                            {"cell": 5, "kind": "dead"}])
    assert rows == [("timeout", message),
                    ("error", "the kernel was killed by SIGSEGV in code cell 4 (`def negate(x):`), so this check could "
                              "not run")]


def test_notes_are_said_once_per_notebook_and_tampering_first():
    sub = stages.Submission(Path(ALPHA), None, notes=["course metadata missing; check cells matched by their content"])
    sub.notebook = nbformat.v4.new_notebook()
    sub.notebook.cells = [_code("checks.double(double)"), _code("checks.negate(negate)")]
    sub.check_cells = {"double": 0, "negate": 1}
    sub.changes = [stages.Change("double", "deleted", "", "checks.double(double)")]
    run = SimpleNamespace(records=[{"cell": 0, "kind": "pass", "stdout": "double: 3 cases passed"},
                                   {"cell": 1, "kind": "pass", "stdout": "negate: 3 cases passed"}],
                          over_time=False, returncode=0, log="")
    course_nb = grading.CourseNotebook(ALPHA, (grading.Check("double", 2, "", {}, ()), grading.Check("negate", 1, "", {}, ())))
    rows = judge.notebook_rows("s", course_nb, sub, run, OPTIONS)
    assert [r.message for r in rows] == [
        "tampered: check cell deleted; graded with the course's check cell. course metadata missing; check cells "
        "matched by their content. double: 3 cases passed",
        "negate: 3 cases passed"]


def test_statuses_are_only_real_statuses():
    assert grading.STATUSES == ("pass", "fail", "timeout", "error", "missing")


# --------------------------------------------------------------------------- shards from Slurm

SLURM = {"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_COUNT": "8"}


@pytest.mark.parametrize("environ, expected", [
    (SLURM, (3, 8)),
    ({**SLURM, "SLURM_ARRAY_TASK_ID": "0", "SLURM_ARRAY_TASK_MIN": "0"}, (1, 8)),
    ({**SLURM, "SLURM_ARRAY_TASK_ID": "8"}, (8, 8)),
    ({"SLURM_ARRAY_TASK_ID": "5", "SLURM_ARRAY_TASK_MIN": "1", "SLURM_ARRAY_TASK_COUNT": "4",
      "SLURM_ARRAY_TASK_STEP": "2"}, (3, 4)),
])
def test_shard_auto_reads_a_slurm_array(environ, expected):
    assert shards.parse_shard("auto", environ) == expected


@pytest.mark.parametrize("environ, said", [
    ({}, "SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT not set"),
    ({"SLURM_ARRAY_TASK_ID": "2", "SLURM_JOB_ID": "77"}, "SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT not set"),
    ({**SLURM, "SLURM_ARRAY_TASK_ID": "three"}, "got SLURM_ARRAY_TASK_ID='three'"),
    ({**SLURM, "SLURM_ARRAY_TASK_ID": "9"}, "got task 9 of 8 from 1 in steps of 1"),
    ({**SLURM, "SLURM_ARRAY_TASK_ID": "7", "SLURM_ARRAY_TASK_COUNT": "3"}, "one range"),
])
def test_shard_auto_outside_a_slurm_array_says_what_it_expected(environ, said):
    with pytest.raises(ValueError) as raised:
        shards.parse_shard("auto", environ)
    assert str(raised.value).startswith("shard: --shard auto expects a Slurm array job: SLURM_ARRAY_TASK_ID, "
                                        "SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT")
    assert said in str(raised.value)


def test_shard_auto_through_the_command_line(tiny, tmp_path, monkeypatch, capsys):
    (tmp_path / "class").mkdir()
    for name in ("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_COUNT"):
        monkeypatch.delenv(name, raising=False)
    code = grading.main([str(tmp_path / "class"), "--out", str(tmp_path / "out"), "--shard", "auto",
                         "--course", str(tiny.notebooks), "--no-progress"])
    assert code == 2 and "--shard auto expects a Slurm array job" in capsys.readouterr().err
    monkeypatch.setenv("SLURM_ARRAY_TASK_ID", "2")
    monkeypatch.setenv("SLURM_ARRAY_TASK_MIN", "1")
    monkeypatch.setenv("SLURM_ARRAY_TASK_COUNT", "3")
    assert grading.main([str(tmp_path / "class"), "--out", str(tmp_path / "out"), "--shard", "auto",
                         "--course", str(tiny.notebooks), "--no-progress"]) == 0
    assert json.loads((tmp_path / "out" / "results.json").read_text(encoding="utf-8"))["shard"] == "2/3"


# --------------------------------------------------------------------------- the sandbox's command line

def test_sandbox_command_shows_only_the_system_python_and_scratch(tmp_path):
    work, home = tmp_path / "job" / "work", Path.home()
    args = runner.sandbox_command("/usr/bin/bwrap", work, work, [str(tmp_path / "class"), str(home)],
                                  runner.Options(sandbox=True, scratch_mb=64))
    joined = " ".join(args)
    for flag in ("--die-with-parent", "--unshare-all", "--new-session"):
        assert flag in args
    assert f"--size {64 * 2**20} --tmpfs {work}" in joined
    assert ["--ro-bind", str(work), runner.SANDBOX_INPUT] == args[args.index(runner.SANDBOX_INPUT) - 2:
                                                                  args.index(runner.SANDBOX_INPUT) + 1]
    writable = [args[i + 1] for i, a in enumerate(args) if a in ("--bind", "--dev-bind")]
    assert writable == [], "nothing of the host may be mounted writable"
    bound = [args[i + 2] for i, a in enumerate(args) if a == "--ro-bind"]
    assert str(home) not in bound and str(tmp_path) not in bound and "/" not in bound
    assert Path(sys.prefix).as_posix() in bound or any(Path(sys.prefix).is_relative_to(b) for b in bound)


def test_a_missing_bwrap_is_an_error_before_anything_is_graded(tiny, tmp_path, monkeypatch):
    (tmp_path / "class" / "a").mkdir(parents=True)
    monkeypatch.setattr(runner.shutil, "which", lambda name: None)
    with pytest.raises(runner.SandboxUnavailable, match=r"needs bubblewrap \(bwrap\).*apt-get install bubblewrap"):
        grading.grade(tmp_path / "class", tmp_path / "out", sandbox=True, course_dir=tiny.notebooks, progress=False)
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- what the plugin reads of nbval

def test_nbval_still_has_what_the_plugin_reads():
    """The plugin reads nbval's items and notebook, never replaces their methods; this says at once
    when an nbval release renames what it reads (the end-to-end tests would only show odd rows)."""
    import inspect

    from nbval import plugin

    cell_init = inspect.getsource(plugin.IPyNbCell.__init__)
    for attribute in ("self.cell_num", "self.cell", "self.test_outputs", "self.output_timeout"):
        assert f"{attribute} = " in cell_init, attribute
    assert "self.timed_out = False" in inspect.getsource(plugin.IPyNbFile.__init__)
    assert "self.parent.timed_out = True" in inspect.getsource(plugin.IPyNbCell.runtest)
    assert issubclass(plugin.NbCellError, Exception) and hasattr(plugin.IPyNbFile, "kernel")
