"""Optical flow: Lucas-Kanade (unit 3), Horn-Schunck (unit 4), error measures and flow files.

Flow fields are pairs of arrays ``(U, V)`` indexed ``[row, col]``: ``U`` is the motion
along x (columns), ``V`` along y (rows), in pixels per frame. A pixel at (x, y) in the
first frame is found at (x + U[y, x], y + V[y, x]) in the second. NaN marks an estimate
the method declares unreliable.

How the methods share their pyramid, warp and derivatives: :mod:`motionlab.flow._coarse_to_fine`.
"""

from ._coarse_to_fine import gaussian_pyramid, warp  # noqa: F401  (the one pyramid and the one warp)

from .metrics import *  # noqa: F401,F403
from .lucas_kanade import *  # noqa: F401,F403
from .horn_schunck import *  # noqa: F401,F403
from .io import *  # noqa: F401,F403
from .egomotion import *  # noqa: F401,F403
