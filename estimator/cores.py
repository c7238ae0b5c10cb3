"""Filter cores: the state, its covariance, the time update and the measurement update.

All cores share one small interface, used by estimator.flight.FlightEstimator once per 1 ms step:

    core.predict(phase, u, q_scale)            time update to this step
    nu, s, token = core.innovation(m)          innovation and its variance for a Measurement m
    core.accept(token)                         use it (sequential cores apply it at once)
    core.end_step()                            batch cores (H-infinity) apply what they accepted

A Measurement is linear (a C row `c`, value z, variance r) or the barometric pressure through the
height state (kind "pressure_nl": z in Pa, p0 and T0 of that barometer), which the EKF linearises and
the UKF pushes through its sigma points.

| core          | time update                  | measurement update                               | source |
|---------------|------------------------------|--------------------------------------------------|--------|
| KalmanCore    | (P1)-(P2), estimator.kalman  | sequential scalar (C1')-(C3')                    | thesis 2.6.1 |
| EkfCore       | as Kalman (dynamics linear)  | h(x) = p(h), H = dp/dh at the estimate            | Simon 2006, 13.2 |
| UkfCore       | sigma points through Ad      | sigma points through h(x), scalar at a time      | Julier & Uhlmann 2004; Simon 14.3 |
| HinfCore      | P = Ad P Ad^T + GQG^T         | P = P (I - theta P + C^T R^-1 C P)^-1, once per step | Simon 2006, 11.3 (eq. 11.89) |
| RoseCore      | as Kalman, Q scaled          | as Kalman; R per source and Q scale adapted      | Marchthaler & Dingler 2017, ROSE |
| SteadyCore    | x = Ad x                     | x = x + k (z - c^T x), k precomputed per phase    | AltOS; Simon 7.3 |
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from estimator import barometric, kalman, linalg
from estimator.config import PHASES, EstimatorConfig
from estimator.discretize import discrete_q, discretize
from estimator.models import ModelSpec


class Measurement(NamedTuple):
    """One scalar measurement for a core (a named tuple: several are made per 1 ms step)."""

    kind: str  # "linear" or "pressure_nl"
    z: float
    r: float  # variance
    c: np.ndarray | None = None
    source: str = ""
    p0_pa: float = 0.0
    t0_k: float = 288.15
    lapse: float = 0.0065
    pad_elevation_m: float = 0.0

    def pressure(self, h_m):
        """Pressure the barometer reads at geometric height h_m above the pad."""
        big_h = barometric.geopotential_above_pad(h_m, self.pad_elevation_m)
        return barometric.pressure_at(big_h, self.p0_pa, self.t0_k, self.lapse)


class KalmanCore:
    def __init__(self, model: ModelSpec, config: EstimatorConfig, x0: np.ndarray, P0: np.ndarray):
        self.model = model
        self.config = config
        self.x = np.asarray(x0, dtype=float).copy()
        self.P = np.asarray(P0, dtype=float).copy()
        self.schedule_k = 0.0
        self._phase_mats = {}
        for phase in PHASES:
            d0 = discretize(model.A, model.B, model.G, config.dt_s, config.discretization)
            Q = discrete_q(config.q_c(phase), config.dt_s, config.discretization)
            mats = {"Ad": d0.Ad, "Bd": d0.Bd, "Gd": d0.Gd, "Q": Q, "GQG": d0.Gd @ Q @ d0.Gd.T}
            if model.A_scheduled is not None:
                d1 = discretize(model.A + model.A_scheduled, model.B, model.G, config.dt_s, config.discretization)
                mats["dAd"] = d1.Ad - d0.Ad
                mats["dGd"] = d1.Gd - d0.Gd
            self._phase_mats[phase] = mats
        # the noise input that a Q schedule or adaptation scales: jerk, or the acceleration input's noise
        scaled = [i for i, name in enumerate(model.noise_inputs) if name in ("jerk", "accel_noise")]
        self._jerk_column = scaled[0] if scaled else None

    # -- time update ------------------------------------------------------------------------
    def transition(self, phase: str):
        m = self._phase_mats[phase]
        if "dAd" in m:
            return m["Ad"] + self.schedule_k * m["dAd"], m["Gd"] + self.schedule_k * m["dGd"]
        return m["Ad"], m["Gd"]

    def process_noise(self, phase: str, Gd, q_scale: float):
        m = self._phase_mats[phase]
        if "dAd" not in m and q_scale == 1.0:
            return m["GQG"]
        Q = m["Q"]
        if q_scale != 1.0 and self._jerk_column is not None:
            Q = Q.copy()
            Q[self._jerk_column, self._jerk_column] *= q_scale
        return Gd @ Q @ Gd.T

    def predict(self, phase: str, u=None, q_scale: float = 1.0) -> None:
        Ad, Gd = self.transition(phase)
        Bd = self._phase_mats[phase]["Bd"] if u is not None else None
        self.x, self.P = kalman.predict(
            self.x,
            self.P,
            Ad,
            self.process_noise(phase, Gd, q_scale),
            Bd,
            None if u is None else np.array([u], dtype=self.x.dtype),
        )

    # -- measurement update -------------------------------------------------------------------
    def predicted(self, m: Measurement):
        """(predicted measurement, H row) of the estimate."""
        if m.kind == "linear":
            return m.c @ self.x, m.c
        h = self.x[0]
        big_h = barometric.geopotential_above_pad(h, m.pad_elevation_m)
        p = barometric.pressure_at(big_h, m.p0_pa, m.t0_k, m.lapse)
        H = np.zeros(self.model.n, dtype=self.x.dtype)
        H[0] = -barometric.G0 * p / (barometric.R_AIR * (m.t0_k - m.lapse * big_h))  # dp/dh (dH/dh ~ 1)
        return p, H

    def innovation(self, m: Measurement):
        z_hat, H = self.predicted(m)
        nu, s, Pc = kalman.innovation_scalar(self.x, self.P, m.z, H, m.r, predicted=z_hat)
        return nu, s, (nu, s, Pc, m)

    def accept(self, token) -> None:
        nu, s, Pc, _ = token
        self.x, self.P, _ = kalman.update_scalar(self.x, self.P, nu, s, Pc)

    def inflate(self, H, extra_variance: float) -> None:
        """Model mismatch (e.g. at burnout): add variance along the measured direction."""
        self.P = self.P + np.outer(H, H) * extra_variance

    def end_step(self) -> None:
        pass


class EkfCore(KalmanCore):
    """Extended Kalman filter: the linear model's time update; barometers measured as pressure
    through the barometric formula, linearised at the estimate each time (KalmanCore.predicted)."""


class UkfCore(KalmanCore):
    """Unscented Kalman filter, scaled sigma points (alpha, beta, kappa) = (1, 2, 0): 2n + 1 points

        chi_0 = x,  chi_i = x +- sqrt(n + lambda) L_i  (L L^T = P, Cholesky),  lambda = alpha^2 (n + kappa) - n
        Wm_0 = lambda / (n + lambda),  Wc_0 = Wm_0 + 1 - alpha^2 + beta,  W_i = 1 / (2 (n + lambda))

    Time update pushes the points through Ad (the dynamics are linear, so this equals (P2)); each
    scalar measurement is predicted from the points: z_hat = sum W z_i, s = sum W (z_i - z_hat)^2 + r,
    P_xz = sum W (chi_i - x)(z_i - z_hat), k = P_xz / s.
    """

    ALPHA, BETA, KAPPA = 1.0, 2.0, 0.0

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        n = self.model.n
        lam = self.ALPHA**2 * (n + self.KAPPA) - n
        self.gamma = float(np.sqrt(n + lam))
        self.wm = np.full(2 * n + 1, 1.0 / (2 * (n + lam)))
        self.wc = self.wm.copy()
        self.wm[0] = lam / (n + lam)
        self.wc[0] = self.wm[0] + 1 - self.ALPHA**2 + self.BETA

    def sigma_points(self):
        L = linalg.cholesky(self.P) * self.gamma
        return np.vstack([self.x[None, :], self.x + L.T, self.x - L.T])  # rows: points

    def predict(self, phase: str, u=None, q_scale: float = 1.0) -> None:
        Ad, Gd = self.transition(phase)
        chi = self.sigma_points() @ Ad.T
        if u is not None:
            chi = chi + self._phase_mats[phase]["Bd"][:, 0] * u
        self.x = self.wm @ chi
        d = chi - self.x
        self.P = (d.T * self.wc) @ d + self.process_noise(phase, Gd, q_scale)

    def innovation(self, m: Measurement):
        chi = self.sigma_points()
        if m.kind == "linear":
            zs = chi @ m.c
        else:
            zs = np.array([m.pressure(p[0]) for p in chi], dtype=chi.dtype)
        z_hat = self.wm @ zs
        dz = zs - z_hat
        s = self.wc @ (dz * dz) + m.r
        Pxz = (chi - self.x).T @ (self.wc * dz)
        nu = m.z - z_hat
        return nu, s, (nu, s, Pxz, m)

    def accept(self, token) -> None:
        nu, s, Pxz, _ = token
        k = Pxz / s
        self.x = self.x + k * nu
        self.P = self.P - np.outer(k, k) * s


class HinfCore(KalmanCore):
    """H-infinity filter (Simon 2006, section 11.3, eq. 11.89, with S = I and L = I), in a
    posteriori form so that a step may carry any set of measurements:

        M = I - theta P + sum_j c_j c_j^T P / r_j          (over this step's accepted samples)
        P+ = P M^-1,  x+ = x + P+ sum_j c_j (z_j - c_j^T x) / r_j
        then the time update P = Ad P+ Ad^T + Gd Q Gd^T

    theta = 0 is the Kalman filter in information form. theta > 0 trades mean-square optimality
    for a bound on the worst-case error; P+ must stay positive definite (checked)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._pending = []

    def innovation(self, m: Measurement):
        z_hat, H = self.predicted(m)
        nu = m.z - z_hat
        s = H @ self.P @ H + m.r
        return nu, s, (nu, H, m.r)

    def accept(self, token) -> None:
        self._pending.append(token)

    def end_step(self) -> None:
        n = self.model.n
        # keep I - theta P positive definite (the H-infinity existence condition) with a cheap bound:
        # lambda_max(P) <= trace(P), so theta <= 0.5 / trace(P) leaves I - theta P >= I / 2
        trace = sum(float(self.P[i, i]) for i in range(n))
        theta = min(self.config.hinf_theta, 0.5 / trace) if trace > 0 else 0.0
        if not self._pending and theta == 0.0:
            return
        info = np.zeros((n, n), dtype=self.P.dtype)
        weighted = np.zeros(n, dtype=self.x.dtype)
        for nu, H, r in self._pending:
            info = info + np.outer(H, H) / r
            weighted = weighted + H * (nu / r)
        M = np.eye(n) - theta * self.P + info @ self.P
        P_post = self.P @ linalg.inverse(M)
        P_post = (P_post + P_post.T) * 0.5
        if np.linalg.eigvalsh(np.asarray(P_post, dtype=float)).min() <= 0:
            # theta too large for this P: fall back to the Kalman step this time
            M = np.eye(n) + info @ self.P
            P_post = self.P @ linalg.inverse(M)
        self.x = self.x + P_post @ weighted
        self.P = P_post
        self._pending = []


class RoseCore(KalmanCore):
    """ROSE, "rapid ongoing stochastic covariance estimation" (Marchthaler & Dingler 2017, ch. 9):
    a Kalman filter whose noise covariances are estimated while it runs.

        R_s <- (1 - gamma) R_s + gamma (nu^2 - c^T P c)     per source, floored at R_s,min / 4
        q   <- (1 - beta) q + beta clip(nu_a^2 / s_a, 0.1, 100)   scale of the jerk density from
                                                                   the accelerometer's innovation
    The configured R is the starting value and (x 1/4) the floor, so bad data cannot drive R to 0."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.r_estimate: dict[str, float] = {}
        self.q_scale = 1.0

    def predict(self, phase: str, u=None, q_scale: float = 1.0) -> None:
        super().predict(phase, u, q_scale * self.q_scale)

    def innovation(self, m: Measurement):
        r_est = self.r_estimate.get(m.source)
        if r_est is None:
            r_est = m.r
        else:
            r_est = max(r_est, 0.25 * m.r)
        m = Measurement(m.kind, m.z, r_est, m.c, m.source, m.p0_pa, m.t0_k, m.lapse, m.pad_elevation_m)
        return super().innovation(m)

    def accept(self, token) -> None:
        nu, s, Pc, m = token
        gamma, beta = self.config.rose_gamma, self.config.rose_beta
        cPc = s - m.r
        self.r_estimate[m.source] = (1 - gamma) * m.r + gamma * (nu * nu - cPc)
        if m.source.startswith("accel"):
            ratio = min(max(float(nu * nu / s), 0.1), 100.0)
            self.q_scale = (1 - beta) * self.q_scale + beta * ratio
        super().accept(token)


class SteadyCore(KalmanCore):
    """Steady-state gains: x = Ad x; x = x + k (z - c^T x) with k fixed per (phase, source).

    The gains come from `steady_state_gains`: the covariance recursion (P2), (C1')-(C3') run on
    the sensors' nominal schedule until it repeats (periodic steady state), the gain of each
    source averaged over the last period. No covariance at run time: the cheapest option. When
    sensors stop reporting, the table for the sensors still working is used (fixed gains tuned
    for three barometers diverge on one)."""

    def __init__(self, *args, gains: dict, sensors=(), **kwargs):
        super().__init__(*args, **kwargs)
        self.gains = gains  # (set, phase, source) -> (k, s, r); set "all" or "no_accel" (precomputed)
        self.phase = "pad"
        self.sensors = tuple(sensors)
        self._tables: dict[frozenset, dict] = {}
        self._current: dict | None = None  # (phase, source) -> (k, s, r) for the working sensors

    def set_working(self, ids: frozenset) -> None:
        """Switch to the gain table of the sensors that work now (computed once per subset)."""
        if ids not in self._tables:
            all_ids = frozenset(s.id for s in self.sensors if s.kind in ("accelerometer", "barometer", "gps"))
            no_accel = frozenset(s.id for s in self.sensors if s.kind in ("barometer", "gps"))
            label = "all" if ids == all_ids else "no_accel" if ids == no_accel else None
            if label is not None:
                table = {(ph, src): v for (lab, ph, src), v in self.gains.items() if lab == label}
            else:
                from estimator.steady_state import subset_gains

                table = subset_gains(self.config, [s for s in self.sensors if s.id in ids])
            self._tables[ids] = table
        self._current = self._tables[ids]

    def predict(self, phase: str, u=None, q_scale: float = 1.0) -> None:
        self.phase = phase
        Ad, _ = self.transition(phase)
        self.x = Ad @ self.x
        if u is not None:
            self.x = self.x + self._phase_mats[phase]["Bd"][:, 0] * u

    def innovation(self, m: Measurement):
        z_hat, _ = self.predicted(m)
        nu = m.z - z_hat
        if self._current is not None:
            k, s, r = self._current.get((self.phase, m.source), (None, m.r, m.r))
        else:
            k, s, r = self.gains.get(("all", self.phase, m.source), (None, m.r, m.r))
        if k is not None and m.r > r:
            # a de-weighted sample (e.g. transonic barometer): scale the gain like a scalar filter would,
            # k ~ P c / (c P c + r), with c P c = s - r
            k = k * (s / (s - r + m.r))
            s = s - r + m.r
        return nu, s, (nu, k)

    def accept(self, token) -> None:
        nu, k = token
        if k is not None:
            self.x = self.x + k * nu

    def inflate(self, H, extra_variance: float) -> None:
        pass


CORES = {
    "kalman": KalmanCore,
    "ekf": EkfCore,
    "ukf": UkfCore,
    "hinf": HinfCore,
    "rose": RoseCore,
    "steady_state": SteadyCore,
}
