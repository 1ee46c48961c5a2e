"""Checks for unit 5, the Kalman filter: the notes' two functions and their matrix form.

``predict_state`` / ``update_state`` are the notes' 1-D example (state ``[position,
velocity]``, ``F = [[1, 1], [0, 1]]``, ``H = [[1, 0]]``); ``kf_predict`` / ``kf_update``
are the same two steps for any ``F, Q, H, R``. All four must be the textbook filter
(``P <- F P F^T + Q``, ``P <- (I - K H) P`` or its Joseph form), so the hints know the
notes' listing's two simplifications and the usual slips.
"""

from __future__ import annotations

import numpy as np

from ._core import Case, close, compare_tuple_of_arrays, run_check

__all__ = ["predict_state", "update_state", "kf_predict", "kf_update"]

_FORBIDDEN = ["cv2.KalmanFilter", "motionlab.kalman", "filterpy.kalman.KalmanFilter",
              "filterpy.kalman.predict", "filterpy.kalman.update"]
_ATOL = 1e-9

_F1 = np.array([[1.0, 1.0], [0.0, 1.0]])
_H1 = np.array([[1.0, 0.0]])


def _spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.2 * np.eye(n))


def _close(a, b) -> bool:
    return close(a, b, atol=1e-7, rtol=1e-7)


def _pair(actual):
    """(x, P) as float arrays from a student's result, or None if it is not a pair."""
    if not isinstance(actual, (tuple, list)) or len(actual) != 2:
        return None
    try:
        return np.asarray(actual[0], dtype=np.float64), np.asarray(actual[1], dtype=np.float64)
    except (TypeError, ValueError):
        return None


# --------------------------------------------------------------------------- predict

def _predict_args(case):
    """(x, P, F, Q) of a predict case, whichever exercise it belongs to."""
    args = [np.asarray(a, dtype=np.float64) for a in case.args]
    if len(args) == 3:  # predict_state(state, covariance, process_noise)
        x, P, Q = args
        return x, P, _F1, Q
    return tuple(args)


def _hint_column_state(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x = pair[0]
    if x.ndim == 2 and 1 in x.shape and x.size == np.asarray(expected[0]).size:
        return (f"the state comes back as a matrix of shape {x.shape}, but it was given as a 1-D vector of shape "
                f"{np.shape(expected[0])}. Keep states 1-D: with x of shape (n,), F @ x is again (n,); "
                f"do not reshape x into a column (that is filterpy's convention, not this course's).")
    return None


def _predict_variants(case):
    x, P, F, Q = _predict_args(case)
    return {
        "listing": P + Q,
        "one_side": F @ P + Q,
        "one_side_right": P @ F.T + Q,
        "transposed": F.T @ P @ F + Q,
        "no_transpose": F @ P @ F + Q,
        "no_q": F @ P @ F.T,
        "elementwise": F * P * F.T + Q,
    }


def _hint_p_plus_q(actual, expected, case):
    pair = _pair(actual)
    if pair is not None and _close(pair[1], _predict_variants(case)["listing"]) and not _close(pair[1], expected[1]):
        return ("your covariance is P + Q: that is the notes' listing, which never propagates P through the "
                "motion model. The prediction moves the uncertainty with the state: P = F P Fᵀ + Q "
                "(without F the position and the velocity never become correlated, and the velocity is never learned).")
    return None


def _hint_one_sided(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    variants = _predict_variants(case)
    for key in ("one_side", "one_side_right"):
        if _close(pair[1], variants[key]) and not _close(pair[1], expected[1]):
            return ("your covariance multiplies P by F on one side only. A covariance transforms as F P Fᵀ "
                    "(it must stay symmetric): P = F P Fᵀ + Q.")
    return None


def _hint_transposed_f(actual, expected, case):
    pair = _pair(actual)
    if pair is not None and _close(pair[1], _predict_variants(case)["transposed"]) and not _close(pair[1], expected[1]):
        return "you computed Fᵀ P F + Q: the transpose is on the wrong side. It is F P Fᵀ + Q."
    if pair is not None and _close(pair[1], _predict_variants(case)["no_transpose"]) and not _close(pair[1], expected[1]):
        return "you computed F P F + Q: the second F must be transposed (F.T). It is F P Fᵀ + Q."
    return None


def _hint_no_q(actual, expected, case):
    pair = _pair(actual)
    if pair is not None and _close(pair[1], _predict_variants(case)["no_q"]) and not _close(pair[1], expected[1]):
        return ("your covariance is F P Fᵀ without the process noise: add Q, the uncertainty the model itself "
                "adds at every step (without it the filter grows overconfident and stops listening).")
    return None


def _hint_elementwise(actual, expected, case):
    pair = _pair(actual)
    if pair is not None and _close(pair[1], _predict_variants(case)["elementwise"]) and not _close(pair[1], expected[1]):
        return "you multiplied element by element (*). Matrix products are @ (or np.dot)."
    return None


def _hint_state_not_moved(actual, expected, case):
    pair = _pair(actual)
    x, P, F, Q = _predict_args(case)
    if pair is not None and _close(pair[0], x) and not _close(pair[0], expected[0]):
        return "the state did not move: the prediction applies the motion model, x = F x (position += velocity)."
    if pair is not None and _close(pair[0], F.T @ x) and not _close(pair[0], expected[0]):
        return "the state was multiplied by Fᵀ instead of F: x = F x."
    return None


_PREDICT_HINTS = [_hint_column_state, _hint_p_plus_q, _hint_one_sided, _hint_transposed_f, _hint_no_q,
                  _hint_elementwise, _hint_state_not_moved]


def _reference(name):
    def call(*args):
        from motionlab import kalman

        return getattr(kalman, name)(*args)

    call.__name__ = name
    return call


def predict_state(student):
    """Check the notes' ``predict_state(state, covariance, process_noise)`` (their 1-D model)."""
    rng = np.random.default_rng(50)
    cases = [
        Case("a moving state with correlated covariance", (np.array([1.94, 0.75]), np.array([[0.4, 0.2], [0.2, 0.3]]),
                                                           0.1 * np.eye(2))),
        Case("the notes' first step: state [0, 0], covariance I, process noise 0.1 I",
             (np.zeros(2), np.eye(2), 0.1 * np.eye(2))),
        Case("random covariance and full process noise", (rng.normal(size=2), _spd(rng, 2), _spd(rng, 2, 0.3))),
        Case("zero process noise", (np.array([3.0, -1.5]), _spd(rng, 2), np.zeros((2, 2)))),
        Case("a large negative velocity", (np.array([10.0, -4.0]), np.diag([2.0, 5.0]), 0.5 * np.eye(2))),
        Case("inputs as Python lists, as in the notes", ([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[0.1, 0.0], [0.0, 0.1]])),
    ]
    return run_check("predict_state", student, _reference("predict_state"), cases,
                     compare=compare_tuple_of_arrays(["state_predict", "covariance_predict"], atol=_ATOL),
                     hints=_PREDICT_HINTS, forbidden=_FORBIDDEN)


def kf_predict(student):
    """Check ``kf_predict(x, P, F, Q)`` on models of 1 to 4 states."""
    rng = np.random.default_rng(51)
    dt = 0.5
    F4 = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    q4 = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
    cases = [
        Case("the notes' model (n = 2), correlated covariance",
             (np.array([1.94, 0.75]), np.array([[0.4, 0.2], [0.2, 0.3]]), _F1.copy(), 0.1 * np.eye(2))),
        Case("the notes' model (n = 2), first step", (np.zeros(2), np.eye(2), _F1.copy(), 0.1 * np.eye(2))),
        Case("a scalar state (n = 1)", (np.array([2.0]), np.array([[0.5]]), np.array([[0.9]]), np.array([[0.1]]))),
        Case("2-D constant velocity (n = 4), dt = 0.5", (rng.normal(size=4), _spd(rng, 4), F4, np.kron(q4, np.eye(2)))),
        Case("a random 3-state model", (rng.normal(size=3), _spd(rng, 3), rng.normal(size=(3, 3)), _spd(rng, 3, 0.2))),
        Case("zero process noise, non-symmetric F", (np.array([1.0, -2.0]), _spd(rng, 2), np.array([[0.5, 2.0], [0.0, 1.0]]),
                                                    np.zeros((2, 2)))),
    ]
    return run_check("kf_predict", student, _reference("kf_predict"), cases,
                     compare=compare_tuple_of_arrays(["x", "P"], atol=_ATOL),
                     hints=_PREDICT_HINTS, forbidden=_FORBIDDEN)


# --------------------------------------------------------------------------- update

def _update_args(case):
    """(x, P, z, H, R) of an update case, whichever exercise it belongs to."""
    if len(case.args) == 4:  # update_state(state_predict, covariance_predict, measurement, measurement_noise)
        x, P, z, r = case.args
        return (np.asarray(x, dtype=np.float64), np.asarray(P, dtype=np.float64), np.array([float(z)]), _H1,
                np.array([[float(r)]]))
    return tuple(np.asarray(a, dtype=np.float64) for a in case.args)


def _textbook_update(x, P, z, H, R, residual=None):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    y = z - H @ x if residual is None else residual
    return x + K @ y, (np.eye(len(x)) - K @ H) @ P, K


def _hint_r_dropped(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    try:
        xs, Ps, _ = _textbook_update(x, P, z, H, np.zeros_like(R))
    except np.linalg.LinAlgError:
        return None
    if (_close(pair[0], xs) or _close(pair[1], Ps)) and not _close(pair[0], expected[0]):
        return ("your gain uses S = H P Hᵀ alone: the measurement noise is missing. S = H P Hᵀ + R, "
                "K = P Hᵀ S⁻¹; without R the filter trusts every measurement completely.")
    return None


def _hint_velocity_residual(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    m, n = H.shape
    if n < 2 * m:
        return None
    xs, _, K = _textbook_update(x, P, z, H, R, residual=z - x[m:2 * m])
    # The listing copied with the index changed: state[i] + K[i] (z - state[i]), each entry against itself.
    per_entry = x + K[:, 0] * (z[0] - x) if m == 1 else None
    if any(c is not None and _close(pair[0], c) for c in (xs, per_entry)) and not _close(pair[0], expected[0]):
        return ("the residual was taken against the predicted velocity. The measurement is a position, "
                "so compare it with the predicted measurement: y = z - H x (here z - position) for every "
                "entry of the state, the velocity's too.")
    return None


def _hint_residual_sign(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    flipped, _, _ = _textbook_update(x, P, z, H, R, residual=H @ x - z)
    if _close(pair[0], flipped) and not _close(pair[0], expected[0]):
        return "the residual has the wrong sign: it is y = z - H x (measurement minus prediction), then x + K y."
    return None


def _hint_update_elementwise(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    _, _, K = _textbook_update(x, P, z, H, R)
    if _close(pair[1], (np.eye(len(x)) - K @ H) * P) and not _close(pair[1], expected[1]):
        return "you multiplied (I - K H) and P element by element (*). Matrix products are @ (or np.dot)."
    return None


def _hint_listing_rows(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    if H.shape[0] != 1:
        return None
    _, _, K = _textbook_update(x, P, z, H, R)
    rows = (1 - K[:, 0])[:, None] * P
    if _close(pair[1], rows) and not _close(pair[1], expected[1]):
        return ("your covariance scales row i of P by (1 - K[i]): that is the notes' listing. The update is "
                "P = (I - K H) P, a matrix product: with H = [1, 0] row i loses K[i] times the first row of P, "
                "P[i, j] - K[i] P[0, j] (or use the Joseph form (I - K H) P (I - K H)ᵀ + K R Kᵀ).")
    return None


def _hint_covariance_not_updated(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    if _close(pair[1], P) and not _close(pair[1], expected[1]):
        return ("the covariance came back unchanged: a measurement reduces the uncertainty, "
                "P = (I - K H) P (or the Joseph form).")
    if _close(pair[0], x) and not _close(pair[0], expected[0]):
        return "the state came back unchanged: x = x + K (z - H x)."
    return None


def _hint_plus_khp(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    _, _, K = _textbook_update(x, P, z, H, R)
    if _close(pair[1], (np.eye(len(x)) + K @ H) @ P) and not _close(pair[1], expected[1]):
        return "your covariance grew: it is (I - K H) P, with a minus (the measurement removes uncertainty)."
    return None


def _hint_inverse_elementwise(actual, expected, case):
    pair = _pair(actual)
    if pair is None:
        return None
    x, P, z, H, R = _update_args(case)
    if H.shape[0] < 2:
        return None
    S = H @ P @ H.T + R
    with np.errstate(divide="ignore", invalid="ignore"):
        K = P @ H.T @ (1.0 / S)
    if np.all(np.isfinite(K)) and _close(pair[0], x + K @ (z - H @ x)) and not _close(pair[0], expected[0]):
        return "you divided by S element by element; K = P Hᵀ S⁻¹ needs the matrix inverse (np.linalg.inv or solve)."
    return None


_UPDATE_HINTS = [_hint_column_state, _hint_listing_rows, _hint_r_dropped, _hint_velocity_residual,
                 _hint_residual_sign, _hint_covariance_not_updated, _hint_plus_khp, _hint_inverse_elementwise,
                 _hint_update_elementwise]


def update_state(student):
    """Check the notes' ``update_state(state_predict, covariance_predict, measurement, measurement_noise)``."""
    rng = np.random.default_rng(52)
    cases = [
        Case("the notes' first measurement 1.2 after the first prediction",
             (np.zeros(2), np.array([[2.1, 1.0], [1.0, 1.1]]), 1.2, 0.5)),
        Case("a later step of the notes' example", (np.array([2.69, 0.75]), np.array([[0.75, 0.38], [0.38, 0.31]]), 3.5, 0.5)),
        Case("random covariance, negative measurement", (rng.normal(size=2), _spd(rng, 2), -2.3, 0.8)),
        Case("very noisy measurement (R = 100)", (np.array([1.0, 1.0]), np.array([[1.0, 0.5], [0.5, 1.0]]), 5.0, 100.0)),
        Case("very precise measurement (R = 1e-4)", (np.array([1.0, 1.0]), np.array([[1.0, 0.5], [0.5, 1.0]]), 5.0, 1e-4)),
        Case("inputs as Python lists, as in the notes", ([1.0, 1.0], [[1.1, 0.0], [0.0, 1.1]], 2.1, 0.5)),
    ]
    return run_check("update_state", student, _reference("update_state"), cases,
                     compare=compare_tuple_of_arrays(["state_estimate", "covariance_estimate"], atol=_ATOL),
                     hints=_UPDATE_HINTS, forbidden=_FORBIDDEN)


def kf_update(student):
    """Check ``kf_update(x, P, z, H, R)`` with 1 and 2 measured values."""
    rng = np.random.default_rng(53)
    H2 = np.hstack([np.eye(2), np.zeros((2, 2))])
    cases = [
        Case("the notes' first update in matrix form (n = 2, m = 1)",
             (np.array([0.0, 0.0]), np.array([[2.1, 1.0], [1.0, 1.1]]), np.array([1.2]), _H1.copy(), np.array([[0.5]]))),
        Case("a scalar state (n = 1, m = 1)", (np.array([2.0]), np.array([[0.5]]), np.array([3.0]), np.array([[1.0]]),
                                               np.array([[0.25]]))),
        Case("2-D tracking: position measured (n = 4, m = 2)", (rng.normal(size=4), _spd(rng, 4), rng.normal(size=2) * 3,
                                                                 H2, np.diag([4.0, 1.0]))),
        Case("a random 3-state model, full H and correlated R", (rng.normal(size=3), _spd(rng, 3), rng.normal(size=2),
                                                                 rng.normal(size=(2, 3)), _spd(rng, 2, 0.5))),
        Case("very noisy measurement (R = 100 I)", (np.array([1.0, 1.0]), np.array([[1.0, 0.5], [0.5, 1.0]]),
                                                    np.array([5.0]), _H1.copy(), np.array([[100.0]]))),
    ]
    return run_check("kf_update", student, _reference("kf_update"), cases,
                     compare=compare_tuple_of_arrays(["x", "P"], atol=_ATOL),
                     hints=_UPDATE_HINTS, forbidden=_FORBIDDEN)
