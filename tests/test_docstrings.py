"""No docstring in motionlab holds a control character (a "\f" in ``\frac`` of a non-raw docstring does)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import motionlab

ALLOWED = {"\n", "\t"}


def _modules():
    names = [motionlab.__name__]
    names += [info.name for info in pkgutil.walk_packages(motionlab.__path__, prefix="motionlab.")]
    return sorted(names)


def _docstrings(module):
    """(qualified name, docstring) of the module and of everything defined in it, methods included."""
    yield module.__name__, module.__doc__
    seen = set()
    stack = [(module.__name__, obj) for obj in vars(module).values()]
    while stack:
        prefix, obj = stack.pop()
        target = obj.fget if isinstance(obj, property) else getattr(obj, "__func__", obj)
        if not (inspect.isfunction(target) or inspect.isclass(target)) or id(target) in seen:
            continue
        if getattr(target, "__module__", None) != module.__name__:
            continue
        seen.add(id(target))
        name = f"{prefix}.{target.__name__}"
        yield name, target.__doc__
        if inspect.isclass(target):
            stack += [(name, member) for member in vars(target).values()]


@pytest.mark.parametrize("name", _modules())
def test_no_docstring_holds_a_control_character(name):
    module = importlib.import_module(name)
    bad = [(where, sorted({repr(c) for c in doc if ord(c) < 32 and c not in ALLOWED}))
           for where, doc in _docstrings(module) if doc and any(ord(c) < 32 and c not in ALLOWED for c in doc)]
    assert not bad, f"control characters in docstrings (write them r\"\"\"...\"\"\"): {bad}"


def test_the_walk_finds_the_docstrings_it_checks():
    # The walk reaches a method's docstring and a nested module's: a broken walk would pass vacuously.
    from motionlab import kalman
    from motionlab.flow import lucas_kanade

    found = dict(_docstrings(kalman))
    assert found["motionlab.kalman.KalmanFilter.update"] == kalman.KalmanFilter.update.__doc__
    assert "motionlab.flow.lucas_kanade" in _modules() and "motionlab.checks" in _modules()
    assert "\\frac" in lucas_kanade.__doc__
