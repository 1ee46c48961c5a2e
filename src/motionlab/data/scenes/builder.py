"""What every scene builder shares: the decorator that records its parameters, and the checks of the nuisances."""

from __future__ import annotations

import functools
import inspect

import numpy as np

from ..._validate import check_positive_int, check_seed, check_size
from .render import check_nuisances
from .types import Scene

__all__ = ["SCENES", "builder"]

#: Every scene builder by name, in the order they are defined; filled by :func:`builder`.
#: (``sorted(SCENES)`` lists the scenes; the library itself calls the builders directly.)
SCENES: dict = {}

#: The smallest frame side a builder accepts unless it says otherwise.
MIN_SIZE = 48


def builder(func=None, *, recorded_when_set=()):
    """Register a scene builder in :data:`SCENES` and record its arguments as the scene's ``params``.

    ``params`` holds every argument of the call by name, defaults included, in the order of the
    signature (lists and tuples as tuples), before any check: the record of how the scene was
    asked for. A name in ``recorded_when_set`` is recorded only when it is true, after the
    others (an option added later, so that the parameters of the scenes made before stay as
    they were).
    """
    if func is None:
        return functools.partial(builder, recorded_when_set=tuple(recorded_when_set))
    signature = inspect.signature(func)

    @functools.wraps(func)
    def build(*args, **kwargs) -> Scene:
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        params = {name: tuple(value) if isinstance(value, (tuple, list)) else value
                  for name, value in bound.arguments.items() if name not in recorded_when_set}
        params.update({name: bound.arguments[name] for name in recorded_when_set if bound.arguments[name]})
        scene = func(*args, **kwargs)
        scene.params = params
        return scene

    SCENES[func.__name__] = build
    return build


def common(n_frames, size, noise, flicker, shake, seed, minimum=MIN_SIZE):
    """The checks every builder makes: ``(T, H, W, nuisance)``, ``nuisance`` the keywords of :func:`render`."""
    n_frames = check_positive_int(n_frames, "n_frames", minimum=2)
    H, W = check_size(size, minimum=minimum)
    noise, flicker, shake = check_nuisances(noise, flicker, shake)
    return n_frames, H, W, dict(noise=noise, flicker=flicker, shake=shake, seed=check_seed(seed))


def line_path(start, velocity, t0, n_frames) -> np.ndarray:
    """Centre positions start + velocity * (t - t0), t = 0..T-1."""
    t = np.arange(n_frames, dtype=np.float64)[:, None] - t0
    return np.asarray(start, np.float64) + t * np.asarray(velocity, np.float64)
