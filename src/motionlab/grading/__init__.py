"""Grading a class with nbval: ``motionlab grade SUBMISSIONS --out RESULTS``.

``SUBMISSIONS/<student>/`` holds a student's notebooks under the course's file names (any
subset). Each notebook goes through a chain of small steps:

- :mod:`.course`: the course's notebooks and check cells, from its student notebooks;
- :mod:`.stages`: ``PREPARE = (read, identify, restore_checks, clear_outputs, dedupe_ids,
  index_checks)``. The file is read without trusting it, recognised by its course metadata or,
  when that is missing, by its check cells' content, and every check cell the submission
  changed is put back from the course, each change a typed record;
- :mod:`.runner`: a scratch copy and one plain nbval subprocess (``pytest --nbval-lax``), under
  bubblewrap with ``sandbox=True``, with :mod:`.nbval_plugin` recording how each cell ended;
- :mod:`.judge`: a check passes exactly when nbval says its cell passed; the statuses;
- :mod:`.report`: grades.csv, summary.csv, feedback/, results.json and logs/;
- :mod:`.batch` (the class, ``--jobs`` at a time), :mod:`.shards`, :mod:`.merge`, :mod:`.cli`.

The instructor's guide is a chapter of the book (book/instructors.md).
"""

from .batch import grade, grade_notebook
from .cli import main
from .course import COURSE, COURSE_KERNELS, Check, CourseNotebook, filled_in, fingerprint, load_course
from .judge import Row
from .merge import merge
from .report import GRADES_COLUMNS, RESULTS_FORMAT, STATUSES, Gradebook, summary_text, write_results
from .runner import Options, SandboxUnavailable
from .shards import parse_shard, shard_from_slurm, shard_of
from .stages import PREPARE, Change, Prepared, Submission, prepare_submission

__all__ = [
    "STATUSES", "GRADES_COLUMNS", "RESULTS_FORMAT", "COURSE", "COURSE_KERNELS",
    "Check", "CourseNotebook", "Change", "Submission", "Prepared", "Row", "Gradebook", "Options", "SandboxUnavailable",
    "PREPARE", "load_course", "fingerprint", "prepare_submission", "filled_in",
    "shard_of", "parse_shard", "shard_from_slurm", "grade", "grade_notebook", "merge", "write_results",
    "summary_text", "main",
]
