"""The Kalman unit's checks, both ways: correct implementations written here pass, and a catalogue of
typical wrong ones (the notes' listing among them) is rejected with the hint that explains it."""

from __future__ import annotations

import numpy as np
import pytest

from motionlab import checks

F1 = np.array([[1.0, 1.0], [0.0, 1.0]])
H1 = np.array([[1.0, 0.0]])


# --------------------------------------------------------------------------- correct implementations

def good_kf_predict(x, P, F, Q):
    F = np.asarray(F, float)
    return F @ np.asarray(x, float), F @ np.asarray(P, float) @ F.T + np.asarray(Q, float)


def good_kf_update(x, P, z, H, R):
    """The simple form P = (I - K H) P, with an explicit inverse."""
    x, P, z, H, R = (np.asarray(a, float) for a in (x, P, z, H, R))
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), (np.eye(len(x)) - K @ H) @ P


def good_kf_update_joseph(x, P, z, H, R):
    """The Joseph form, with solve instead of inv."""
    x, P, z, H, R = (np.asarray(a, float) for a in (x, P, z, H, R))
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    A = np.eye(len(x)) - K @ H
    return x + K @ (z - H @ x), A @ P @ A.T + K @ R @ K.T


def good_predict_state(state, covariance, process_noise):
    return good_kf_predict(state, covariance, F1, process_noise)


def good_update_state(state_predict, covariance_predict, measurement, measurement_noise):
    return good_kf_update(state_predict, covariance_predict, [measurement], H1, [[measurement_noise]])


def test_correct_implementations_pass(capsys):
    assert checks.predict_state(good_predict_state) == 6
    assert checks.update_state(good_update_state) == 6
    assert checks.kf_predict(good_kf_predict) == 6
    assert checks.kf_update(good_kf_update) == 5
    assert checks.kf_update(good_kf_update_joseph) == 5
    out = capsys.readouterr().out
    assert "predict_state: 6 cases passed" in out and "kf_update: 5 cases passed" in out


def test_scalar_loop_implementation_of_the_notes_passes(capsys):
    """The notes' own style (lists, element by element), with the textbook equations, is accepted."""

    def predict_state(state, covariance, process_noise):
        (p00, p01), (p10, p11) = covariance
        q = process_noise
        state_predict = np.array([state[0] + state[1], state[1]], dtype=float)
        covariance_predict = np.array([
            [p00 + p01 + p10 + p11 + q[0][0], p01 + p11 + q[0][1]],
            [p10 + p11 + q[1][0], p11 + q[1][1]],
        ], dtype=float)
        return state_predict, covariance_predict

    def update_state(state_predict, covariance_predict, measurement, measurement_noise):
        P = np.asarray(covariance_predict, dtype=float)
        s = P[0, 0] + measurement_noise
        K = P[:, 0] / s
        y = measurement - state_predict[0]
        return (np.asarray(state_predict, dtype=float) + K * y,
                P - np.outer(K, P[0, :]))

    checks.predict_state(predict_state)
    checks.update_state(update_state)


# --------------------------------------------------------------------------- the notes' listing (as given)

def listing_predict_state(state, covariance, process_noise):
    state_predict = [state[0] + state[1], state[1]]
    covariance_predict = [[covariance[0][0] + process_noise[0][0], covariance[0][1] + process_noise[0][1]],
                          [covariance[1][0] + process_noise[1][0], covariance[1][1] + process_noise[1][1]]]
    return np.array(state_predict, dtype=float), np.array(covariance_predict, dtype=float)


def listing_update_state(state_predict, covariance_predict, measurement, measurement_noise):
    K = [covariance_predict[0][0] / (covariance_predict[0][0] + measurement_noise),
         covariance_predict[1][0] / (covariance_predict[0][0] + measurement_noise)]
    state_estimate = [state_predict[0] + K[0] * (measurement - state_predict[0]),
                      state_predict[1] + K[1] * (measurement - state_predict[0])]
    covariance_estimate = [[(1 - K[0]) * covariance_predict[0][0], (1 - K[0]) * covariance_predict[0][1]],
                           [(1 - K[1]) * covariance_predict[1][0], (1 - K[1]) * covariance_predict[1][1]]]
    return np.array(state_estimate, dtype=float), np.array(covariance_estimate, dtype=float)


def test_listing_predict_is_rejected_for_p_plus_q():
    with pytest.raises(AssertionError, match=r"P \+ Q: that is the notes' listing"):
        checks.predict_state(listing_predict_state)


def test_listing_update_is_rejected_for_row_scaling():
    with pytest.raises(AssertionError, match=r"scales row i of P by \(1 - K\[i\]\): that is the notes' listing"):
        checks.update_state(listing_update_state)


# --------------------------------------------------------------------------- wrong predictions

def _predict_with(covariance_rule):
    def kf_predict(x, P, F, Q):
        x, P, F, Q = (np.asarray(a, float) for a in (x, P, F, Q))
        return F @ x, covariance_rule(P, F, Q)
    return kf_predict


def _as_notes(kf_predict_like):
    def predict_state(state, covariance, process_noise):
        return kf_predict_like(state, covariance, F1, process_noise)
    return predict_state


WRONG_PREDICTIONS = [
    ("P + Q", lambda P, F, Q: P + Q, r"P \+ Q: that is the notes' listing"),
    ("F P + Q", lambda P, F, Q: F @ P + Q, r"on one side only"),
    ("P F^T + Q", lambda P, F, Q: P @ F.T + Q, r"on one side only"),
    ("F^T P F + Q", lambda P, F, Q: F.T @ P @ F + Q, r"transpose is on the wrong side"),
    ("no Q", lambda P, F, Q: F @ P @ F.T, r"without the process noise: add Q"),
    ("elementwise", lambda P, F, Q: F * P * F.T + Q, r"element by element"),
    ("F P F + Q", lambda P, F, Q: F @ P @ F + Q, r"F P F \+ Q: the second F must be transposed"),
]


@pytest.mark.parametrize("label, rule, hint", WRONG_PREDICTIONS, ids=[w[0] for w in WRONG_PREDICTIONS])
def test_wrong_kf_predict_is_rejected_with_its_hint(label, rule, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.kf_predict(_predict_with(rule))


@pytest.mark.parametrize("label, rule, hint", WRONG_PREDICTIONS, ids=[w[0] for w in WRONG_PREDICTIONS])
def test_wrong_predict_state_is_rejected_with_its_hint(label, rule, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.predict_state(_as_notes(_predict_with(rule)))


def test_predict_state_that_does_not_move_is_rejected():
    def predict_state(state, covariance, process_noise):
        _, P = good_predict_state(state, covariance, process_noise)
        return np.asarray(state, float).copy(), P

    with pytest.raises(AssertionError, match=r"the state did not move"):
        checks.predict_state(predict_state)


def test_column_state_is_rejected():
    def kf_predict(x, P, F, Q):
        x_new, P_new = good_kf_predict(x, P, F, Q)
        return x_new.reshape(-1, 1), P_new

    with pytest.raises(AssertionError, match=r"expected shape \(2,\), got shape \(2, 1\)[\s\S]*Keep states 1-D"):
        checks.kf_predict(kf_predict)

    def update_state(state_predict, covariance_predict, measurement, measurement_noise):
        x = np.asarray(state_predict, float).reshape(2, 1)
        P = np.asarray(covariance_predict, float)
        S = H1 @ P @ H1.T + measurement_noise
        K = P @ H1.T / S
        return x + K * (measurement - H1 @ x), (np.eye(2) - K @ H1) @ P

    with pytest.raises(AssertionError, match=r"state_estimate: expected shape \(2,\), got shape \(2, 1\)[\s\S]*Keep states 1-D"):
        checks.update_state(update_state)


def test_prediction_that_mutates_its_inputs_is_rejected():
    def kf_predict(x, P, F, Q):
        x[:] = F @ x
        P[:] = F @ P @ F.T + Q
        return x, P

    with pytest.raises(AssertionError, match=r"modified its argument 1, `x`, in place.*x = x.copy\(\)"):
        checks.kf_predict(kf_predict)

    def predict_state(state, covariance, process_noise):
        covariance += process_noise  # the in-place slip that changes the caller's matrix
        x, P = good_predict_state(state, covariance - process_noise, process_noise)
        return x, P

    with pytest.raises(AssertionError, match=r"modified its argument 2, `covariance`, in place.*covariance = covariance.copy\(\)"):
        checks.predict_state(predict_state)


def test_opencv_inside_the_exercise_is_rejected():
    import cv2

    def kf_predict(x, P, F, Q):
        n = len(x)
        kf = cv2.KalmanFilter(n, 1, 0, cv2.CV_64F)
        kf.transitionMatrix = np.asarray(F, float)
        kf.processNoiseCov = np.asarray(Q, float)
        kf.statePost = np.asarray(x, float).reshape(-1, 1)
        kf.errorCovPost = np.asarray(P, float)
        kf.predict()
        return kf.statePre.ravel().copy(), kf.errorCovPre.copy()

    with pytest.raises(AssertionError, match=r"calls cv2.KalmanFilter, which this exercise asks you to write"):
        checks.kf_predict(kf_predict)

    def update_state(state_predict, covariance_predict, measurement, measurement_noise):
        kf = cv2.KalmanFilter(2, 1, 0, cv2.CV_64F)
        kf.measurementMatrix = H1.copy()
        kf.measurementNoiseCov = np.array([[float(measurement_noise)]])
        kf.statePre = np.asarray(state_predict, float).reshape(2, 1)
        kf.errorCovPre = np.asarray(covariance_predict, float)
        kf.correct(np.array([[float(measurement)]]))
        return kf.statePost.ravel().copy(), kf.errorCovPost.copy()

    with pytest.raises(AssertionError, match=r"calls cv2.KalmanFilter"):
        checks.update_state(update_state)


def test_library_and_filterpy_inside_the_exercise_are_rejected():
    from filterpy.kalman import predict as filterpy_predict

    from motionlab import kalman

    with pytest.raises(AssertionError, match=r"calls motionlab.kalman"):
        checks.kf_predict(lambda x, P, F, Q: kalman.predict(x, P, F, Q))
    with pytest.raises(AssertionError, match=r"calls filterpy.kalman.predict"):
        checks.kf_predict(lambda x, P, F, Q: filterpy_predict(np.asarray(x, float), np.asarray(P, float), F, Q))


# --------------------------------------------------------------------------- wrong updates

def _update_with(mistake):
    def kf_update(x, P, z, H, R):
        x, P, z, H, R = (np.asarray(a, float) for a in (x, P, z, H, R))
        return mistake(x, P, z, H, R)
    return kf_update


def _as_notes_update(kf_update_like):
    def update_state(state_predict, covariance_predict, measurement, measurement_noise):
        return kf_update_like(state_predict, covariance_predict, [measurement], H1, [[measurement_noise]])
    return update_state


def _r_dropped(x, P, z, H, R):
    S = H @ P @ H.T
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), (np.eye(len(x)) - K @ H) @ P


def _velocity_residual(x, P, z, H, R):
    m = H.shape[0]
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    predicted = x[m:2 * m] if len(x) >= 2 * m else H @ x  # the slip needs a velocity to pick
    return x + K @ (z - predicted), (np.eye(len(x)) - K @ H) @ P


def _per_entry_residual(x, P, z, H, R):
    """The listing's update with the second line's index changed: state[1] + K[1] (z - state[1])."""
    S = H @ P @ H.T + R
    K = (P @ H.T @ np.linalg.inv(S))[:, 0]
    P_new = P - np.outer(K, P[0])
    return np.array([x[0] + K[0] * (z[0] - x[0])] + [x[i] + K[i] * (z[0] - x[i]) for i in range(1, len(x))]), P_new


def _flipped_residual(x, P, z, H, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (H @ x - z), (np.eye(len(x)) - K @ H) @ P


def _elementwise_covariance_update(x, P, z, H, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), (np.eye(len(x)) - K @ H) * P


def _row_scaled(x, P, z, H, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), (1 - K[:, 0])[:, None] * P


def _no_covariance_update(x, P, z, H, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), P.copy()


def _plus_khp(x, P, z, H, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), (np.eye(len(x)) + K @ H) @ P


def _elementwise_inverse(x, P, z, H, R):
    S = H @ P @ H.T + R
    K = P @ H.T @ (1.0 / S)
    return x + K @ (z - H @ x), (np.eye(len(x)) - K @ H) @ P


WRONG_UPDATES = [
    ("R dropped", _r_dropped, r"S = H P Hᵀ alone: the measurement noise is missing"),
    ("residual against velocity", _velocity_residual, r"residual was taken against the predicted velocity"),
    ("row-scaled covariance", _row_scaled, r"scales row i of P by \(1 - K\[i\]\)"),
    ("covariance not updated", _no_covariance_update, r"covariance came back unchanged"),
    ("(I + K H) P", _plus_khp, r"covariance grew: it is \(I - K H\) P"),
    ("residual H x - z", _flipped_residual, r"residual has the wrong sign: it is y = z - H x"),
    ("(I - K H) * P", _elementwise_covariance_update, r"\(I - K H\) and P element by element"),
]


def test_listing_with_the_velocity_line_against_the_velocity_is_rejected():
    """state[1] + K[1] (z - state[1]): the notes' listing with its index 'corrected'."""
    with pytest.raises(AssertionError, match=r"residual was taken against the predicted velocity"):
        checks.update_state(_as_notes_update(_update_with(_per_entry_residual)))


@pytest.mark.parametrize("label, mistake, hint", WRONG_UPDATES, ids=[w[0] for w in WRONG_UPDATES])
def test_wrong_update_state_is_rejected_with_its_hint(label, mistake, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.update_state(_as_notes_update(_update_with(mistake)))


@pytest.mark.parametrize("label, mistake, hint",
                         WRONG_UPDATES + [("elementwise S inverse", _elementwise_inverse, r"element by element")],
                         ids=[w[0] for w in WRONG_UPDATES] + ["elementwise S inverse"])
def test_wrong_kf_update_is_rejected_with_its_hint(label, mistake, hint):
    with pytest.raises(AssertionError, match=hint):
        checks.kf_update(_update_with(mistake))


def test_update_that_mutates_its_inputs_is_rejected():
    def kf_update(x, P, z, H, R):
        x_new, P_new = good_kf_update(x, P, z, H, R)
        x[:] = x_new
        return x, P_new

    with pytest.raises(AssertionError, match=r"modified its argument 1, `x`, in place.*x = x.copy\(\)"):
        checks.kf_update(kf_update)


def test_unfinished_exercise_says_not_implemented():
    def update_state(state_predict, covariance_predict, measurement, measurement_noise):
        raise NotImplementedError()

    with pytest.raises(AssertionError, match=r"not implemented yet"):
        checks.update_state(update_state)


def test_a_result_that_is_not_a_pair_is_explained():
    with pytest.raises(AssertionError, match=r"expected a tuple of 2 arrays \(x, P\)"):
        checks.kf_predict(lambda x, P, F, Q: np.asarray(F) @ np.asarray(x))
