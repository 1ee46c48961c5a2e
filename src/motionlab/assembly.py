"""Unit 6 runs the student's own system: their functions where finished, the course's where not.

Two sources of a student's pieces:

- the earlier units' notebooks beside unit 6's (:func:`earlier_pieces`, through
  :func:`motionlab.exercises.assemble`, which reads the saved notebooks);
- unit 6's own exercises, defined in the running kernel (:func:`yours_or_course`).

Each prints, or returns, one line saying whose pieces ran. :data:`COURSE` holds the
stand-ins: the course's version of every exercise unit 6 runs, with the exercise's signature.
A debug exercise still as it was handed out (:data:`STARTERS`) is not the student's work yet:
the course's version stands in for it, as for an earlier notebook's untouched starter.
"""

from __future__ import annotations

import ast
import hashlib
import inspect
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from . import exercises, flow, gesture, kalman, stabilize, track
from .checks._core import with_stand_ins

__all__ = ["COURSE", "EARLIER", "STARTERS", "EarlierPieces", "earlier_pieces", "fingerprint", "yours_or_course"]


def _one_size_noise(measured):
    """The notes' one process and measurement variance for every column (0.01 and 4)."""
    k = np.shape(measured)[1]
    return np.full(k, 0.01), np.full(k, 4.0)


COURSE: dict[str, Callable] = {
    # units 3 to 5, with the exercises' signatures
    "lucas_kanade_vectorized": lambda I1, I2, window_size, min_eigenvalue=1.0: flow.lucas_kanade(I1, I2, window_size, min_eigenvalue),
    "hs_derivatives": flow.hs_derivatives,
    "hs_iterate": lambda Ix, Iy, It, alpha=5.0, num_iter=100, U0=None, V0=None:
        flow.hs_iterate(Ix, Iy, It, alpha, num_iter, U0=U0, V0=V0),
    "coarse_to_fine": lambda I1, I2, levels=4, alpha=5.0, num_iter=100, warps=3:
        flow.horn_schunck(I1, I2, alpha, num_iter, levels, warps=warps, scale=0.5, solver="jacobi"),
    "kf_predict": kalman.kf_predict,
    "kf_update": kalman.kf_update,
    "rts_smoother": kalman.rts_smoother,
    "kalman_filter": lambda measurements, F, H, Q, R, x0, P0: kalman.batch_filter(measurements, F, H, Q, R, x0, P0)[:2],
    "constant_velocity_2d": lambda dt, accel_var: kalman.constant_velocity_model(2, dt, process_var=accel_var)[::2],
    # unit 6 (for the stabilizer's and the swipe's design exercises, the notes' own choice: one q and r for every
    # column, a fixed 0.5 px of flow; for box_motion, a reading that meets the exercise's check, since later cells
    # build on it)
    "moving_average": stabilize.moving_average,
    "stabilizing_corrections": stabilize.stabilizing_corrections,
    "choose_stabilizer_noise": _one_size_noise,
    "iou_matrix": track.iou_matrix,
    "associate": track.associate,
    "box_motion": lambda U, V, box: track.box_motion(U, V, box, fastest=0.1),
    "dominant_motion": gesture.dominant_motion,
    "classify_swipe": gesture.classify_swipe,
    "focus_of_expansion": flow.focus_of_expansion,
    "time_to_contact": flow.time_to_contact,
}

EARLIER = {
    "03_lucas_kanade.ipynb": ["lucas_kanade_vectorized"],
    "04_horn_schunck.ipynb": ["hs_derivatives", "hs_iterate", "coarse_to_fine"],
    "05_kalman_filter.ipynb": ["kf_predict", "kf_update", "kalman_filter", "rts_smoother", "constant_velocity_2d"],
}


# The fingerprint (see :func:`fingerprint`) of each debug exercise's starter, as the student
# version hands it out; tests/test_assembly.py recomputes it from the generated notebook.
STARTERS = {"associate": "710e61c80223247d619c721140b8dd87174102972838d14fe7dc917375e18431"}

# What a composed piece is made of, to say whose it is.
_COMPOSED = {"horn_schunck": ("hs_derivatives", "hs_iterate")}


class EarlierPieces(dict):
    """The earlier units' functions by name, knowing which ones the course's stand in for."""

    def __init__(self, functions: Mapping[str, Callable], stand_ins: set[str]):
        super().__init__(functions)
        self.stand_ins = frozenset(stand_ins)

    def _is_course(self, name: str) -> bool:
        return all(part in self.stand_ins for part in _COMPOSED.get(name, (name,)))

    def whose(self, name: str) -> str:
        """``"your"``, ``"the course's"``, or, for a piece composed of both, ``"your and the course's"``."""
        parts = _COMPOSED.get(name, (name,))
        course = [part in self.stand_ins for part in parts]
        return "the course's" if all(course) else "your" if not any(course) else "your and the course's"

    def line(self, *names: str) -> str:
        """One line saying which of ``names`` are the student's and which the course's stand-ins."""
        yours = [n for n in names if self.whose(n) == "your"]
        theirs = [n for n in names if n not in yours]
        text = f"from units 3-5: yours: {', '.join(yours) or 'none'}"
        return text + (f"; the course's, since yours is unfinished or missing: {', '.join(theirs)}" if theirs else "")


def earlier_pieces(directory: str | Path = ".") -> tuple[EarlierPieces, str]:
    """The student's functions of units 3 to 5 (:data:`EARLIER`) from the notebooks in ``directory``.

    Returns the functions by name (the course's where the student's is unfinished or the
    notebook is missing; :meth:`EarlierPieces.whose` says which) and the lines saying whose each
    one is, one per notebook. Unit 4's ``horn_schunck`` is composed, as that notebook composes it,
    of the ``hs_derivatives`` and ``hs_iterate`` found.
    """
    functions, lines = {}, []
    for notebook, names in EARLIER.items():
        found, line = exercises.assemble(Path(directory) / notebook, names, COURSE)
        functions.update(found)
        lines.append(line)
    functions["horn_schunck"] = _horn_schunck(functions["hs_derivatives"], functions["hs_iterate"])
    stand_ins = {name for name, function in functions.items() if function is COURSE.get(name)}
    return EarlierPieces(functions, stand_ins), "\n".join(lines)


def _horn_schunck(derivatives: Callable, iterate: Callable) -> Callable:
    """Unit 4's horn_schunck, as the notebook composes it: the derivatives, then the iterations from zero."""
    def horn_schunck(I1, I2, alpha=5.0, num_iter=100):
        return iterate(*derivatives(I1, I2), alpha, num_iter)

    return horn_schunck


def _finished(function) -> bool:
    try:
        return not exercises.definitions(inspect.getsource(function)).unfinished
    except (OSError, TypeError, SyntaxError):
        return True


def fingerprint(function) -> str | None:
    """SHA-256 of a function's code, docstring, comments and layout left out; None without its source."""
    try:
        tree = ast.parse(inspect.cleandoc("\n" + inspect.getsource(function)))
    except (OSError, TypeError, SyntaxError):
        return None
    definition = tree.body[0]
    if not isinstance(definition, ast.FunctionDef):
        return None
    body = definition.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    return hashlib.sha256(ast.dump(ast.Module(body=body, type_ignores=[])).encode()).hexdigest()


def _untouched_starter(name: str, function) -> bool:
    return name in STARTERS and fingerprint(function) == STARTERS[name]


def yours_or_course(names, namespace: Mapping, earlier: EarlierPieces | None = None,
                    uses: tuple[str, ...] = ()) -> dict[str, Callable]:
    """The functions ``names`` from ``namespace`` (a notebook's globals) where finished, else the course's.

    A finished function that calls an unfinished exercise by name gets the course's version of
    that one; a debug exercise still as handed out counts as unfinished. Prints one line saying
    whose each function is, and, with ``earlier`` (from :func:`earlier_pieces`), a second line
    for the earlier units' pieces ``uses`` that the cell runs too.
    """
    unfinished = {name: reference for name, reference in COURSE.items()
                  if name in namespace and (not _finished(namespace[name]) or _untouched_starter(name, namespace[name]))}
    missing = [name for name in names if name not in namespace]
    chosen = {}
    for name in names:
        if name in unfinished or name in missing:
            chosen[name] = COURSE[name]
        else:
            chosen[name] = with_stand_ins(namespace[name], unfinished) if unfinished else namespace[name]
    starters = [name for name in names if name in unfinished and _untouched_starter(name, namespace[name])]
    theirs = [name for name in names if (name in unfinished or name in missing) and name not in starters]
    line = f"from this notebook: yours: {', '.join(n for n in names if n not in theirs + starters) or 'none'}"
    if theirs:
        line += f"; the course's, since yours is unfinished: {', '.join(theirs)}"
    if starters:
        line += f"; the course's, since yours is still the broken starter: {', '.join(starters)}"
    print(line)
    if earlier is not None and uses:
        print(earlier.line(*uses))
    return chosen
