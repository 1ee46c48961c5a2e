"""The course's shape, measured on solutions/: the student does the main ideas, and reads little.

Bounds (issue 17): each unit notebook (01-06) has at least 6 exercises and the course at least 40;
the student writes at least 15 % of each notebook's code lines, all of them inside exercise
functions; no run of more than 12 cells without something to do; at most 3,000 words of prose on
the main path and 350 in any markdown cell; every unit asks written questions, each answer in a
cell of its own; and the notebooks never speak of the project's own targets or benchmarks.
"""

import re
from pathlib import Path

import nbformat
import pytest

from notebook_shape import answer_text_outside_markers, is_answer, shape, source

SOLUTIONS = Path(__file__).resolve().parents[1] / "solutions"
UNITS = sorted(p for p in SOLUTIONS.glob("0[1-6]*.ipynb"))
ALL = sorted(SOLUTIONS.glob("*.ipynb"))
IDS = [p.stem for p in UNITS]

MIN_EXERCISES, MIN_COURSE_EXERCISES = 6, 40
MIN_STUDENT_SHARE = 0.15
MAX_IDLE_RUN = 12
MAX_MAIN_PATH_WORDS, MAX_CELL_WORDS = 3000, 350
# The project's own yardsticks, which mean nothing to a learner.
PROJECT_TALK = re.compile(r"REPORT\.md|benchmarks?/|\b(?:speed|accuracy|unit'?s?|our) targets?\b|"
                          r"\btargets? (?:is |are |was )?(?:reached|met|missed)\b", re.IGNORECASE)


def test_there_are_six_unit_notebooks():
    assert [p.stem[:2] for p in UNITS] == ["01", "02", "03", "04", "05", "06"]


@pytest.mark.parametrize("path", UNITS, ids=IDS)
def test_each_unit_has_enough_exercises(path):
    found = shape(path).exercises
    assert len(found) >= MIN_EXERCISES, f"{path.name}: {len(found)} exercises ({', '.join(found)})"


def test_the_course_has_enough_exercises():
    total = sum(len(shape(p).exercises) for p in UNITS)
    assert total >= MIN_COURSE_EXERCISES, total


@pytest.mark.parametrize("path", UNITS, ids=IDS)
def test_the_student_writes_a_real_share_of_the_code(path):
    s = shape(path)
    assert s.student_share >= MIN_STUDENT_SHARE, f"{path.name}: the student writes {s.student_share:.1%} of the code lines"


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
def test_solution_blocks_are_inside_exercise_functions(path):
    assert shape(path).unindented_solution_lines == [], path.name


@pytest.mark.parametrize("path", UNITS, ids=IDS)
def test_no_long_run_of_cells_without_something_to_do(path):
    s = shape(path)
    assert s.longest_idle_run <= MAX_IDLE_RUN, (
        f"{path.name}: {s.longest_idle_run} cells in a row from cell {s.idle_run_start} with no exercise, "
        f"written question or **Predict** prompt")


@pytest.mark.parametrize("path", UNITS, ids=IDS)
def test_the_main_path_is_short(path):
    s = shape(path)
    assert s.main_path_words <= MAX_MAIN_PATH_WORDS, f"{path.name}: {s.main_path_words} words before 'Going further'"


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
def test_no_markdown_cell_needs_scrolling(path):
    s = shape(path)
    assert s.largest_markdown_words <= MAX_CELL_WORDS, (
        f"{path.name}: cell {s.largest_markdown_cell} has {s.largest_markdown_words} words")


@pytest.mark.parametrize("path", UNITS, ids=IDS)
def test_every_unit_asks_written_questions(path):
    assert shape(path).questions >= 1, path.name


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
def test_an_answer_cell_holds_only_the_answer(path):
    for i, cell in enumerate(nbformat.read(path, as_version=4).cells):
        if is_answer(cell):
            assert answer_text_outside_markers(cell) == "", f"{path.name} cell {i} holds more than its answer"


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
def test_the_notebooks_never_speak_of_our_targets(path):
    for i, cell in enumerate(nbformat.read(path, as_version=4).cells):
        texts = [source(cell)] + [output.get("text", "") for output in cell.get("outputs", [])]
        for text in texts:
            found = PROJECT_TALK.search(text if isinstance(text, str) else "".join(text))
            assert not found, f"{path.name} cell {i}: '{found.group(0)}'"
