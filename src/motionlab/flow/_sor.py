r"""Multicolour successive over-relaxation for the per-pixel 2x2 systems of Horn-Schunck's energies.

Horn-Schunck's energy, quadratic or reweighted (the lagged diffusivity of the robust variant), has
at each pixel ``p`` the normal equations

.. math::

    (A_p + d_p I)\, w_p = \sum_q c_{pq} w_q - b_p, \qquad d_p = \sum_q c_{pq},

with :math:`w_p = (u_p, v_p)`, :math:`A_p` a symmetric 2x2 matrix from the data term, and
:math:`c_{pq}` the smoothness coefficient of the neighbour ``q``. Successive over-relaxation
(Young 1954) solves each pixel's 2x2 system exactly from its neighbours' latest values and moves
``omega`` times that far. The pixels are split into four colour classes by the parity of their
row and column: no two pixels of a class are 8-neighbours, so a whole class is updated at once,
array by array, and the classes follow each other in Gauss-Seidel order.

Each class is stored as its own array, with a frame of zeros, so that the neighbour of class
``(a, b)`` in direction ``(dy, dx)`` is a shifted view of class ``((a + dy) % 2, (b + dx) % 2)``,
by ``((a + dy) // 2, (b + dx) // 2)``. :class:`MulticolourSOR` keeps these arrays for one grid, so
that the solves of one pyramid level (one per warp or weight update) reuse them.

References
----------
.. [1] D. M. Young, "Iterative Methods for Solving Partial Difference Equations of Elliptic
   Type", Trans. AMS 76, 92-111, 1954.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable, Sequence

import cv2
import numpy as np

#: The four colour classes, as (row parity, column parity), in the order they are updated.
COLOURS = ((0, 0), (1, 1), (0, 1), (1, 0))


class MulticolourSOR:
    r"""The solver of the systems above on one grid: its packed arrays, reused from one solve to the next.

    Parameters
    ----------
    shape : (H, W)
        The image grid.
    dtype : np.float32 or np.float64
        The precision of the iteration.
    directions : sequence of (dy, dx)
        The neighbours ``q = p + (dy, dx)`` that the coefficients of :meth:`solve` belong to,
        ``|dy|, |dx| <= 1``.
    clamp : bool
        True: a neighbour outside the image is the nearest border pixel (a replicated border,
        Horn & Schunck's average); False: the coefficients already vanish beyond the border.
    symmetric : bool
        True: each coefficient :math:`c_{p, p + d}` is also the coefficient of ``p`` in the equation
        of ``p + d`` (a smoothness term on pairs), so ``directions`` lists one direction of each pair
        and the opposite ones are not stored; needs ``clamp=False``.
    arena : Arena, optional
        Where the buffers come from (see :mod:`motionlab.flow._arena`); fresh arrays by default.
    """

    def __init__(self, shape, dtype, directions: Sequence[tuple[int, int]], clamp: bool = True,
                 symmetric: bool = False, arena=None):
        if symmetric and clamp:
            raise ValueError("symmetric coefficients need clamp=False (the replicated border is not symmetric)")
        self.shape, self.dtype = tuple(shape), np.dtype(dtype)
        self.directions, self.clamp, self.symmetric, self._arena = tuple(directions), clamp, symmetric, arena
        self.rows, self.cols = (self.shape[0] + 1) // 2, (self.shape[1] + 1) // 2
        packed = (2, 2, self.rows, self.cols)
        # the extra pixels of an odd side are inert: zero coefficients and zero flow, never written
        self.frame = self._zeros("frame", (2, 2, 2, self.rows + 2, self.cols + 2))   # (u or v, class, framed)
        self.weights = {}                       # direction -> framed packed coefficients, after the border rule
        self.diagonal = self._zeros("diagonal", packed)
        self.m11, self.m12, self.m22, self.det, self.inverse, self.off_diagonal = (
            self._zeros(name, packed) for name in ("m11", "m12", "m22", "det", "inverse", "off-diagonal"))
        self.on_diagonal, self.b, self.rhs = (self._zeros(name, (2, *packed)) for name in ("on-diagonal", "b", "rhs"))
        self.totals = self._zeros("totals", (2, self.rows, self.cols))
        self._constants = None

    def _zeros(self, name, shape):
        """A zeroed buffer, from ``arena`` (an :class:`~motionlab.flow._arena.Arena`) if one was given."""
        if self._arena is None:
            return np.zeros(shape, self.dtype)
        array = self._arena("sor", name, shape=shape, dtype=self.dtype)
        array.fill(0)
        return array

    def solve(self, A11, A12, A22, B1, B2, coefficients, U, V, omega: float, num_iter: int, tol: float = 0.0,
              callback: Callable | None = None, out=None):
        """``num_iter`` sweeps from ``(U, V)`` (fewer once no component moves by more than ``tol``).

        ``coefficients`` follow ``directions``, each a scalar or an (H, W) array. Returns
        ``(U, V, sweeps run)``, ``U`` and ``V`` in the pair ``out`` if given; ``callback(k, U, V)``
        (float64) after each sweep.
        """
        self._set_coefficients(coefficients)
        self._set_system(A11, A12, A22, B1, B2, omega)
        for k in (0, 1):
            _pack_into(self.frame[k, :, :, 1:-1, 1:-1], (U, V)[k])
        sweep = self._sweep_calls(1.0 - omega, tol)
        for k in range(num_iter):
            self._changes = []
            for function, arguments in sweep:
                function(*arguments)
            if callback is not None:
                callback(k + 1, *(x.astype(np.float64) for x in self.flow()))
            if tol and max(self._changes) < tol:
                return (*self.flow(out), k + 1)
        return (*self.flow(out), num_iter)

    def flow(self, out=None):
        """The current (U, V), unpacked (into the pair ``out`` if given)."""
        out = out or (None, None)
        return tuple(_unpack(self.frame[k, :, :, 1:-1, 1:-1], self.shape, out[k]) for k in (0, 1))

    def _set_coefficients(self, coefficients):
        if len(coefficients) != len(self.directions):
            raise ValueError(f"expected {len(self.directions)} coefficients, one per direction; got {len(coefficients)}")
        if all(np.isscalar(c) for c in coefficients):     # Horn-Schunck's constant weights: packed once per grid
            constants = tuple(map(float, coefficients))
            if constants != self._constants:
                self._constants = constants
                self._use(_constant_weights(self.shape, self.dtype.str, self.directions, constants, self.clamp))
            return
        self._constants = None
        weights = _border_rule(zip(self.directions, coefficients), self.shape, self.dtype, self.clamp)
        if weights.keys() != self.weights.keys() or any(not w.flags.writeable for w in self.weights.values()):
            self._use({d: self._zeros(("weight", d), self.frame.shape[1:]) for d in weights})
        for direction, weight in weights.items():
            _pack_into(self.weights[direction][:, :, 1:-1, 1:-1], weight)
        self._set_diagonal()

    def _use(self, weights):
        """Solve with these framed packed coefficients from now on."""
        self.weights = weights
        self._plan = [self._class_plan(a, b) for a, b in COLOURS]
        self._set_diagonal()

    def _set_diagonal(self):
        """d_p, the sum of the coefficients of p's equation."""
        for (sums, _, _), (a, b) in zip(self._plan, COLOURS):
            diagonal = self.diagonal[a, b]
            diagonal.fill(0)
            for _, coefficient in sums[0][1]:
                cv2.add(diagonal, coefficient, dst=diagonal)      # the coefficients are strided views

    def _neighbour(self, framed, a, b, dy, dx):
        """The view of ``framed`` (a packed array with a frame) that holds, for each pixel of class (a, b),
        the value of its neighbour in direction (dy, dx)."""
        ry, rx = 1 + (a + dy) // 2, 1 + (b + dx) // 2
        return framed[(a + dy) % 2, (b + dx) % 2, ry:ry + self.rows, rx:rx + self.cols]

    def _class_plan(self, a, b):
        """The views that the update of class (a, b) reads and writes, made once: per component, the
        neighbours of its sum with their coefficients; then its 2x2 solve."""
        coefficients = [((dy, dx), weight[a, b, 1:-1, 1:-1]) for (dy, dx), weight in self.weights.items()]
        if self.symmetric:                # c_{p, p - d} is c_{p - d, p}, stored at p - d
            coefficients += [((-dy, -dx), self._neighbour(weight, a, b, -dy, -dx))
                             for (dy, dx), weight in self.weights.items()]
        sums, solves, Q = [], [], self.frame
        for k in (0, 1):
            neighbours = [(self._neighbour(Q[k], a, b, dy, dx), c) for (dy, dx), c in coefficients]
            sums.append((self.totals[k], neighbours))
            solves.append((Q[k, a, b, 1:-1, 1:-1], self.rhs[k, a, b], self.on_diagonal[k, a, b], self.totals[k],
                           self.off_diagonal[a, b], self.totals[1 - k]))
        return sums, solves, Q[:, a, b, 1:-1, 1:-1]

    def _set_system(self, A11, A12, A22, B1, B2, omega):
        """omega M^-1 = omega / det [[m22, -m12], [-m12, m11]] per pixel, M = A + d I, and -omega M^-1 b."""
        m11, m12, m22, det, inverse = self.m11, self.m12, self.m22, self.det, self.inverse
        _pack_into(m11, A11), _pack_into(m12, A12), _pack_into(m22, A22)
        m11 += self.diagonal
        m22 += self.diagonal
        np.multiply(m11, m22, out=det)
        det -= np.multiply(m12, m12, out=inverse)
        inverse.fill(0)
        np.divide(omega, det, out=inverse, where=det != 0)   # inert pixels stay put
        np.multiply(m22, inverse, out=self.on_diagonal[0])
        np.multiply(m11, inverse, out=self.on_diagonal[1])
        np.multiply(m12, inverse, out=self.off_diagonal)
        np.negative(self.off_diagonal, out=self.off_diagonal)   # shared by u and v
        b = self.b
        for k, B in enumerate((B1, B2)):
            _pack_into(b[k], B)
        for k in (0, 1):                                     # -omega M^-1 b, det as scratch
            np.multiply(self.on_diagonal[k], b[k], out=self.rhs[k])
            self.rhs[k] += np.multiply(self.off_diagonal, b[1 - k], out=det)
        np.negative(self.rhs, out=self.rhs)

    def _sweep_calls(self, keep, tol):
        """One sweep over the four classes as a flat list of (function, arguments), which the interpreter runs
        faster than the nested loops it unrolls; with ``tol``, each class's change is recorded in
        ``self._changes``.

        cv2.accumulateProduct (dst += src1 * src2) is a fused multiply-add: one pass over memory where
        NumPy needs two, and at full speed on the framed views' strides, where NumPy's loops slow down.
        """
        accumulate, calls = cv2.accumulateProduct, []
        for c, (sums, solves, block) in enumerate(self._plan):
            for total, neighbours in sums:                   # sum_q c_pq w_q, for u and for v
                if not neighbours:
                    calls.append((total.fill, (0,)))
                for i, (neighbour, weight) in enumerate(neighbours):
                    calls.append((cv2.multiply, (neighbour, weight, total)) if i == 0 else
                                 (accumulate, (neighbour, weight, total)))
            if tol:
                previous = self._zeros(("previous", c), block.shape)
                calls.append((np.copyto, (previous, block)))
            for w, rhs, diagonal, total, off_diagonal, other in solves:
                # w <- (1 - omega) w + omega M^-1 (sum - b), the last term's -omega M^-1 b precomputed in rhs
                calls += [(cv2.scaleAdd, (w, keep, rhs, w)), (accumulate, (diagonal, total, w)),
                          (accumulate, (off_diagonal, other, w))]
            if tol:
                calls.append((self._record_change, (block, previous)))
        return calls

    def _record_change(self, block, previous):
        self._changes.append(float(np.abs(block - previous).max()))


def _pack_into(out, x):
    """Write the colour classes of the (H, W) image ``x`` into ``out[a, b]`` (2, 2, rows, cols)."""
    for a in (0, 1):
        for b in (0, 1):
            block = x[a::2, b::2]
            out[a, b, :block.shape[0], :block.shape[1]] = block


def _unpack(classes, shape, out=None):
    """The (H, W) image whose colour classes are ``classes[a, b]`` (into ``out`` if given): the inverse of
    :func:`_pack_into`.

    cv2.merge interleaves two classes into the columns of every other row at memory speed, where
    NumPy's transposed copy gathers element by element, ten times slower.
    """
    rows, cols = classes.shape[-2:]
    even = tuple(shape) == (2 * rows, 2 * cols)
    full = out if even and out is not None else np.empty((2 * rows, 2 * cols), classes.dtype)
    for a in (0, 1):
        cv2.merge([classes[a, 0], classes[a, 1]], full[a::2].reshape(rows, cols, 2))
    if even:
        return full
    height, width = shape
    if out is None:
        return full[:height, :width].copy()
    np.copyto(out, full[:height, :width])
    return out


@lru_cache(maxsize=32)
def _constant_weights(shape, dtype, directions, constants, clamp):
    """Framed packed constant coefficients after the border rule, read-only (cached: a pyramid has a few grids)."""
    weights = _border_rule(zip(directions, constants), shape, np.dtype(dtype), clamp)
    rows, cols = (shape[0] + 1) // 2, (shape[1] + 1) // 2
    framed = {}
    for direction, weight in weights.items():
        framed[direction] = np.zeros((2, 2, rows + 2, cols + 2), dtype)
        _pack_into(framed[direction][:, :, 1:-1, 1:-1], weight)
        framed[direction].flags.writeable = False
    return framed


def _border_rule(coefficients, shape, dtype, clamp):
    """{(dy, dx): (H, W) coefficient}; with ``clamp``, the replicated border made explicit.

    A neighbour beyond the border is the nearest border pixel: its coefficient moves to the
    direction that reaches that pixel, or disappears when that pixel is ``p`` itself (it then
    cancels between the two sides of the equation).
    """
    if not clamp:
        return {direction: np.broadcast_to(np.asarray(c, dtype), shape) for direction, c in coefficients}
    weights = {}
    for (dy, dx), c in coefficients:
        c = np.broadcast_to(np.asarray(c, dtype), shape)
        (rows_in, rows_out), (cols_in, cols_out) = _within(dy, shape[0]), _within(dx, shape[1])
        for direction, rows, cols in (((dy, dx), rows_in, cols_in), ((dy, 0), rows_in, cols_out),
                                      ((0, dx), rows_out, cols_in)):
            if direction != (0, 0) and rows.stop > rows.start and cols.stop > cols.start:
                weight = weights.setdefault(direction, np.zeros(shape, dtype))
                weight[rows, cols] += c[rows, cols]
    return weights


def _within(step, n):
    """The indices i of an axis of length n whose neighbour i + step is on it, and those whose is not (slices)."""
    if step > 0:
        return slice(0, n - 1), slice(n - 1, n)
    if step < 0:
        return slice(1, n), slice(0, 1)
    return slice(0, n), slice(0, 0)
