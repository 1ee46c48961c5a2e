"""The multicolour SOR of the Horn-Schunck solvers against a direct sparse solve, and the arena its buffers come from."""

import numpy as np
import pytest
from scipy import sparse
from scipy.sparse import linalg

from motionlab.flow._arena import Arena
from motionlab.flow._sor import MulticolourSOR

PAIRS = ((0, 1), (1, 0))


def weighted_system(shape, seed):
    """A random per-pixel data term (A positive definite) and positive pair weights, zero beyond the border."""
    rng = np.random.default_rng(seed)
    height, width = shape
    a, c = rng.uniform(0.0, 2.0, (2, height, width))
    b = rng.uniform(-1.0, 1.0, (height, width))
    A11, A12, A22 = a * a + 0.1, a * b, b * b + c       # [[A11, A12], [A12, A22]] = [a, b]^T [a, b] + diag(0.1, c)
    B1, B2 = rng.normal(size=(2, height, width))
    pair_weights = {d: rng.uniform(0.1, 3.0, shape) for d in PAIRS}
    pair_weights[0, 1][:, -1] = 0
    pair_weights[1, 0][-1, :] = 0
    return (A11, A12, A22, B1, B2), pair_weights


def direct_solution(system, pair_weights, shape):
    """The minimiser of sum_p (w_p^T A_p w_p + 2 b_p . w_p) + sum over pairs c_pq |w_p - w_q|^2, by spsolve."""
    A11, A12, A22, B1, B2 = system
    n = A11.size
    index = np.arange(n).reshape(shape)
    rows, cols, values = [], [], []

    def add(r, c, v):
        rows.append(r.ravel()), cols.append(c.ravel()), values.append(np.broadcast_to(v, r.shape).ravel())

    for offset in (0, n):                       # u's equations, then v's
        add(index + offset, index + offset, (A11 if offset == 0 else A22))
        add(index + offset, index + (n - offset), A12)
    for (dy, dx), c in pair_weights.items():
        p = index[: shape[0] - dy, : shape[1] - dx]
        q = index[dy:, dx:]
        w = c[: shape[0] - dy, : shape[1] - dx]
        for offset in (0, n):
            add(p + offset, p + offset, w), add(q + offset, q + offset, w)
            add(p + offset, q + offset, -w), add(q + offset, p + offset, -w)
    matrix = sparse.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), (2 * n, 2 * n))
    solution = linalg.spsolve(matrix, -np.concatenate([B1.ravel(), B2.ravel()]))
    return solution[:n].reshape(shape), solution[n:].reshape(shape)


@pytest.mark.parametrize("shape", [(12, 16), (13, 17), (1, 9), (7, 1)])
def test_symmetric_pairs_reach_the_direct_solution(shape):
    system, pair_weights = weighted_system(shape, seed=3)
    U_direct, V_direct = direct_solution(system, pair_weights, shape)
    sor = MulticolourSOR(shape, np.float64, PAIRS, clamp=False, symmetric=True)
    zero = np.zeros(shape)
    U, V, _ = sor.solve(*system, [pair_weights[d] for d in PAIRS], zero, zero, 1.5, 600)
    assert np.abs(U - U_direct).max() < 1e-9 and np.abs(V - V_direct).max() < 1e-9


def test_symmetric_pairs_equal_the_four_directions_written_out():
    shape = (11, 14)
    system, pair_weights = weighted_system(shape, seed=5)
    behind = {(0, -1): np.pad(pair_weights[0, 1][:, :-1], ((0, 0), (1, 0))),
              (-1, 0): np.pad(pair_weights[1, 0][:-1, :], ((1, 0), (0, 0)))}
    directions = [(0, 1), (0, -1), (1, 0), (-1, 0)]
    coefficients = [pair_weights[0, 1], behind[0, -1], pair_weights[1, 0], behind[-1, 0]]
    zero = np.zeros(shape)
    four = MulticolourSOR(shape, np.float64, directions, clamp=False).solve(*system, coefficients, zero, zero, 1.8, 7)
    pairs = MulticolourSOR(shape, np.float64, PAIRS, clamp=False, symmetric=True).solve(
        *system, [pair_weights[d] for d in PAIRS], zero, zero, 1.8, 7)
    assert np.abs(four[0] - pairs[0]).max() < 1e-12 and np.abs(four[1] - pairs[1]).max() < 1e-12


def test_a_solver_reused_on_a_new_system_forgets_the_old_one():
    shape = (10, 12)
    first, first_weights = weighted_system(shape, seed=1)
    second, second_weights = weighted_system(shape, seed=2)
    sor = MulticolourSOR(shape, np.float64, PAIRS, clamp=False, symmetric=True, arena=Arena())
    zero = np.zeros(shape)
    sor.solve(*first, [first_weights[d] for d in PAIRS], zero, zero, 1.5, 50)
    U, V, _ = sor.solve(*second, [second_weights[d] for d in PAIRS], zero, zero, 1.5, 600)
    U_direct, V_direct = direct_solution(second, second_weights, shape)
    assert np.abs(U - U_direct).max() < 1e-9 and np.abs(V - V_direct).max() < 1e-9


def test_symmetric_needs_no_replicated_border():
    with pytest.raises(ValueError, match="clamp"):
        MulticolourSOR((4, 4), np.float32, PAIRS, clamp=True, symmetric=True)


def test_a_wrong_number_of_coefficients_is_named():
    sor = MulticolourSOR((4, 5), np.float64, PAIRS, clamp=False, symmetric=True)
    Z = np.zeros((4, 5))
    with pytest.raises(ValueError, match="coefficients"):
        sor.solve(Z, Z, Z, Z, Z, [Z], Z, Z, 1.5, 1)


# --------------------------------------------------------------------------- the arena

def test_the_arena_gives_one_array_per_name_shape_and_dtype():
    arena = Arena()
    a = arena("x", shape=(5, 7))
    assert arena("x", shape=(5, 7)) is a and a.shape == (5, 7) and a.dtype == np.float32
    b, c, d = arena("y", shape=(5, 7)), arena("x", shape=(3, 7)), arena("x", shape=(5, 7), dtype=np.float64)
    arrays = [a, b, c, d]
    for i, x in enumerate(arrays):
        x.fill(i)
    assert [float(x.mean()) for x in arrays] == [0.0, 1.0, 2.0, 3.0]      # no two share memory
    assert d.dtype == np.float64 and c.shape == (3, 7)


def test_after_a_reset_the_arena_hands_out_the_same_memory_again():
    arena = Arena()
    first = arena("x", shape=(100, 100))
    arena.reset()
    second, again = arena("other", shape=(100, 100)), arena("x", shape=(100, 100))
    assert np.shares_memory(first, second) and not np.shares_memory(second, again)   # names forgotten, memory not


def test_the_arena_serves_arrays_larger_than_a_block():
    arena = Arena()
    side = int(np.sqrt(Arena.BLOCK_BYTES / 4)) + 10
    big = arena("big", shape=(side, side))
    small = arena("small", shape=(4, 4))
    big.fill(1.0)
    small.fill(2.0)
    assert big.shape == (side, side) and float(big.min()) == 1.0 and not np.shares_memory(big, small)


def test_a_level_never_reads_the_arena_memory_it_hands_out_again(monkeypatch):
    """An over-deep pyramid repeats its 1x1 top level, whose flow ``coarse_to_fine`` passes on without resampling:
    out of the arena. With every block overwritten (NaN) at each reset, the flows stay those of fresh memory."""
    from motionlab.data import sequences
    from motionlab.flow import horn_schunck, robust_horn_schunck

    pair = sequences.translation(size=(16, 17), shift=(0.6, -0.4))
    runs = [lambda: robust_horn_schunck(pair.frame1, pair.frame2, levels=8),
            lambda: horn_schunck(pair.frame1, pair.frame2, levels=8),
            lambda: horn_schunck(pair.frame1, pair.frame2, levels=8, solver="jacobi")]
    fresh = [run() for run in runs]
    reset = Arena.reset

    def poisoned(self):
        reset(self)
        for block in self._blocks:
            block.fill(255)                     # every float in it a NaN

    monkeypatch.setattr(Arena, "reset", poisoned)
    for run, (U_fresh, V_fresh) in zip(runs, fresh):
        U, V = run()
        assert np.array_equal(U, U_fresh) and np.array_equal(V, V_fresh)
