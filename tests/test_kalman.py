"""The Kalman filter's building blocks against independent references: closed-form
discretisation, scipy's Riccati solution, the batch update, numpy's linear algebra."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from scipy.signal import cont2discrete

from estimator import kalman, linalg
from estimator.config import EstimatorConfig
from estimator.cores import KalmanCore, Measurement, UkfCore
from estimator.discretize import discrete_q, discretize
from estimator.errors import EstimatorConfigError
from estimator.flops import Counted, as_counted, as_float, counting
from estimator.models import MODELS

DT = 0.001


def test_zoh_of_the_point_mass_is_the_closed_form():
    m = MODELS["point_mass"]()
    d = discretize(m.A, m.B, m.G, DT, "zoh")
    closed = np.array([[1, DT, DT**2 / 2], [0, 1, DT], [0, 0, 1]])
    assert np.allclose(d.Ad, closed, atol=1e-15)
    assert np.allclose(d.Gd[:, 0], [DT**3 / 6, DT**2 / 2, DT], atol=1e-18)
    ad, bd, *_ = cont2discrete((m.A, m.G, np.eye(3), np.zeros((3, 1))), DT, method="zoh")
    assert np.allclose(d.Gd, bd, rtol=1e-12, atol=1e-20)
    impulse = discretize(m.A, m.B, m.G, DT, "impulse")
    assert np.allclose(impulse.Gd, closed @ m.G)  # the thesis's Bd = Ad B
    # one random-walk step adds q_c dt of variance to a, whichever the method
    for method in ("zoh", "impulse"):
        dm = discretize(m.A, m.B, m.G, DT, method)
        Q = discrete_q([4.0], DT, method)
        assert (dm.Gd @ Q @ dm.Gd.T)[2, 2] == pytest.approx(4.0 * DT)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_zoh_is_python_controls_c2d_bit_for_bit(name):
    """estimator.discretize computes the zero-order hold itself (python-control costs a fly 2.4 s
    of imports): for every model, the same Ad, Bd and Gd as control.c2d, to the last bit."""
    m = MODELS[name]()
    ours = discretize(m.A, m.B, m.G, DT, "zoh")
    inputs = np.hstack([np.atleast_2d(m.B), np.atleast_2d(m.G)])
    n = m.A.shape[0]
    theirs = control.c2d(control.ss(m.A, inputs, np.eye(n), np.zeros((n, inputs.shape[1]))), DT, method="zoh")
    assert np.array_equal(ours.Ad, np.asarray(theirs.A))
    assert np.array_equal(np.hstack([ours.Bd, ours.Gd]), np.asarray(theirs.B))


def test_pressure_model_schedule_is_exact():
    m = MODELS["pressure"]()
    k = -11.7  # dp/dh in Pa/m near the ground
    d0 = discretize(m.A, m.B, m.G, DT)
    d1 = discretize(m.A + m.A_scheduled, m.B, m.G, DT)
    dk = discretize(m.A + k * m.A_scheduled, m.B, m.G, DT)
    assert np.allclose(d0.Ad + k * (d1.Ad - d0.Ad), dk.Ad, atol=1e-14)
    assert np.allclose(d0.Gd + k * (d1.Gd - d0.Gd), dk.Gd, atol=1e-16)


def _test_system():
    m = MODELS["point_mass"]()
    d = discretize(m.A, m.B, m.G, DT)
    GQG = d.Gd @ discrete_q([100.0], DT) @ d.Gd.T
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # height and acceleration every step
    R = np.diag([0.5**2, 0.05**2])
    return d.Ad, GQG, C, R


def test_kalman_reaches_the_riccati_steady_state():
    Ad, GQG, C, R = _test_system()
    x, P = np.zeros(3), np.eye(3)
    for _ in range(30000):
        x, P = kalman.predict(x, P, Ad, GQG)
        P_prior = P
        for i in range(2):
            nu, s, Pc = kalman.innovation_scalar(x, P, 0.0, C[i], R[i, i])
            x, P, _ = kalman.update_scalar(x, P, nu, s, Pc)
    # scipy: the a priori covariance solves P = Ad P Ad^T - Ad P C^T (C P C^T + R)^-1 C P Ad^T + GQG
    P_are = solve_discrete_are(Ad.T, C.T, GQG, R)
    assert np.allclose(P_prior, P_are, rtol=2e-5, atol=1e-14)  # 30 s of steps: converged to ~1e-5
    K_are = P_are @ C.T @ np.linalg.inv(C @ P_are @ C.T + R)
    _, _, K_batch, _, _ = kalman.update(np.zeros(3), P_prior, np.zeros(2), C, R)
    assert np.allclose(K_batch, K_are, rtol=2e-5, atol=1e-12)
    # python-control's dlqe gives the same gain and covariance (G = I, noise GQG)
    L, P_lqe, _ = control.dlqe(Ad, np.eye(3), C, GQG, R)
    assert np.allclose(P_lqe, P_are, rtol=1e-6, atol=1e-14)


def test_sequential_scalar_updates_equal_the_batch_and_the_thesis_max_r():
    rng = np.random.default_rng(3)
    n = 4
    A = rng.normal(size=(n, n))
    P = A @ A.T + n * np.eye(n)
    x = rng.normal(size=n)
    C = rng.normal(size=(3, n))
    R = np.diag([0.3, 2.0, 0.7])
    z = rng.normal(size=3)
    xs, Ps = x, P
    for i in range(3):
        nu, s, Pc = kalman.innovation_scalar(xs, Ps, z[i], C[i], R[i, i])
        xs, Ps, _ = kalman.update_scalar(xs, Ps, nu, s, Pc)
    xb, Pb, *_ = kalman.update(x, P, z, C, R)
    assert np.allclose(xs, xb, rtol=1e-12) and np.allclose(Ps, Pb, rtol=1e-12)
    # the thesis: a sensor that sent nothing gets its variance "set to the maximum"; updating only
    # with the samples that arrived (rows 0 and 2) is the limit of that
    R_max = R.copy()
    R_max[1, 1] = 1e12
    xm, Pm, *_ = kalman.update(x, P, np.array([z[0], 123.0, z[2]]), C, R_max)
    xa, Pa = x, P
    for i in (0, 2):
        nu, s, Pc = kalman.innovation_scalar(xa, Pa, z[i], C[i], R[i, i])
        xa, Pa, _ = kalman.update_scalar(xa, Pa, nu, s, Pc)
    assert np.allclose(xa, xm, rtol=1e-8, atol=1e-9) and np.allclose(Pa, Pm, rtol=1e-8, atol=1e-9)


def test_ukf_equals_the_kalman_filter_on_a_linear_system():
    config = EstimatorConfig(model="offset", filter="ukf")
    model = MODELS["offset"]()
    P0 = np.diag([4.0, 1.0, 2.0, 0.1])
    kf = KalmanCore(model, config, np.zeros(4), P0)
    ukf = UkfCore(model, config, np.zeros(4), P0)
    m = Measurement("linear", 1.5, 0.2, model.rows["accel"], "accel")
    for core in (kf, ukf):
        core.predict("coast")
        _, _, token = core.innovation(m)
        core.accept(token)
    assert np.allclose(ukf.x, kf.x, rtol=1e-9) and np.allclose(ukf.P, kf.P, rtol=1e-9, atol=1e-12)


def test_small_linear_algebra_matches_numpy():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(5, 5))
    M = A @ A.T + np.eye(5)
    assert np.allclose(linalg.inverse(M), np.linalg.inv(M), rtol=1e-10)
    assert np.allclose(linalg.cholesky(M), np.linalg.cholesky(M), rtol=1e-10)
    assert np.allclose(as_float(linalg.inverse(as_counted(M))), np.linalg.inv(M), rtol=1e-10)
    with pytest.raises(np.linalg.LinAlgError):
        linalg.cholesky(-M)


def test_flop_counter_counts_what_runs():
    n = 4
    P = as_counted(np.eye(n))
    c = np.arange(1.0, n + 1)
    with counting() as counter:
        P @ c
    assert counter.count == n * n + n * (n - 1)  # n^2 multiplications, n(n-1) additions
    x = as_counted(np.zeros(n))
    with counting() as counter:
        nu, s, Pc = kalman.innovation_scalar(x, P, Counted(1.0), c, 0.5)
        kalman.update_scalar(x, P, nu, s, Pc)
    # P c: n(2n-1); s: (2n-1) + 1; nu: (2n-1) + 1; k: n; x: 2n; P: 2 n^2
    expected = n * (2 * n - 1) + 2 * n + 2 * n + n + 2 * n + 2 * n * n
    assert counter.count == expected
    with counting() as counter:
        Counted(2.0) ** 0.19
    assert counter.count == 20


def test_bad_covariances_are_named():
    with pytest.raises(EstimatorConfigError, match="R must be positive definite"):
        kalman.check_covariance("R", [[1.0, 0.0], [0.0, -1.0]])
    with pytest.raises(EstimatorConfigError, match="Q must be 2x2"):
        kalman.check_covariance("Q", np.eye(3), size=2)
    with pytest.raises(EstimatorConfigError, match="symmetric"):
        kalman.check_covariance("P0", [[1.0, 0.5], [0.0, 1.0]])


def test_steady_state_gains_are_the_riccati_gains_when_every_sensor_runs_at_the_loop_rate():
    from estimator.samples import SensorInfo
    from estimator.steady_state import steady_state_gains

    config = EstimatorConfig(model="offset", filter="steady_state")
    sensors = [SensorInfo("acc", "accelerometer", 1000.0), SensorInfo("bar", "barometer", 1000.0)]
    gains = steady_state_gains(config, sensors, settle_s=20.0)
    model = MODELS["offset"]()
    core = KalmanCore(model, config, np.zeros(4), np.eye(4))
    m = core._phase_mats["coast"]
    C = np.vstack([model.rows["accel"], model.rows["height"]])
    r_acc, r_bar = gains[("all", "coast", "acc")][2], gains[("all", "coast", "bar")][2]
    P = solve_discrete_are(m["Ad"].T, C.T, m["GQG"], np.diag([r_acc, r_bar]))
    # the accelerometer is processed first: its gain is the scalar gain on the a priori covariance
    k_acc = P @ C[0] / (C[0] @ P @ C[0] + r_acc)
    assert np.allclose(gains[("all", "coast", "acc")][0], k_acc, rtol=1e-4, atol=1e-12)
    # and the barometer's comes from the covariance after the accelerometer's update
    P1 = P - np.outer(k_acc, P @ C[0])
    k_bar = P1 @ C[1] / (C[1] @ P1 @ C[1] + r_bar)
    assert np.allclose(gains[("all", "coast", "bar")][0], k_bar, rtol=1e-4, atol=1e-12)


def test_compiled_steps_equal_the_numpy_equations():
    """The C steps (estimator/c/ts_kalman.c: what float arrays run) against the numpy expressions
    of estimator.kalman (what the FLOP count runs), written out here: P1-P2 and C1'-C3'; and bit for
    bit against the same sums written as Python loops in index order."""

    def in_index_order(A, B, transposed):
        n = len(A)
        return np.array(
            [
                [sum((A[i, k] * (B[j, k] if transposed else B[k, j]) for k in range(n)), 0.0) for j in range(n)]
                for i in range(n)
            ]
        )

    rng = np.random.default_rng(7)
    for n in (2, 3, 4, 5, 6, 9):  # the models' sizes, which the C unrolls, and two it loops over
        Ad = np.eye(n) + 0.01 * rng.normal(size=(n, n))
        M = rng.normal(size=(n, n))
        P = M @ M.T + np.eye(n)
        GQG = np.diag(rng.uniform(1e-6, 1e-3, n))
        x, Bd, u = rng.normal(size=n), rng.normal(size=(n, 1)), np.array([0.7])
        x1, P1 = kalman.predict(x, P, Ad, GQG, Bd, u)
        assert np.allclose(x1, Ad @ x + Bd @ u, rtol=1e-13, atol=1e-15)
        assert np.allclose(P1, Ad @ P @ Ad.T + GQG, rtol=1e-13, atol=1e-15)
        x0, _ = kalman.predict(x, P, Ad, GQG)
        assert np.allclose(x0, Ad @ x, rtol=1e-13, atol=1e-15)
        c = rng.normal(size=n)
        nu, s, Pc = kalman.innovation_scalar(x, P, 1.5, c, 0.2)
        assert nu == pytest.approx(1.5 - c @ x, rel=1e-13) and s == pytest.approx(c @ P @ c + 0.2, rel=1e-13)
        Pc_in_order = np.array([sum((P[i, j] * c[j] for j in range(n)), 0.0) for i in range(n)])
        assert np.array_equal(Pc, Pc_in_order) and s == sum((c[i] * Pc_in_order[i] for i in range(n)), 0.0) + 0.2
        assert kalman.innovation_scalar(x, P, 1.5, c, 0.2, predicted=0.25)[0] == pytest.approx(1.25, rel=1e-15)
        x2, P2, k = kalman.update_scalar(x, P, nu, s, Pc)
        assert np.allclose(k, P @ c / s, rtol=1e-13)
        assert np.allclose(x2, x + k * nu, rtol=1e-13, atol=1e-15)
        assert np.allclose(P2, P - np.outer(k, P @ c), rtol=1e-12, atol=1e-14)
        # float arrays run the C step: P = (Ad P) Ad^T + GQG, each sum from 0.0 in index order
        assert np.array_equal(P1, in_index_order(in_index_order(Ad, P, False), Ad, True) + GQG)
