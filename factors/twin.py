"""Digital-twin rows and factors: the aircraft's aerodynamic model as a virtual sensor.

Force (keys X pose, V velocity, W wind, B IMU bias):

    e_F = (qbar S / m) [C_X, C_Y, C_Z](V, alpha, beta, rates, controls) + [T(V, throttle, rho, n) / m, 0, 0]
          - (f_imu - b_a - omega' x r - omega x (omega x r))                                    [m/s^2]

    C_X = -C_D cos(alpha) + C_L sin(alpha),  C_Z = -C_D sin(alpha) - C_L cos(alpha),  C = Theta phi

Moment (keys X, V, W):

    e_M = I^-1 (qbar S [b C_l, c C_m, b C_n] - omega x I omega) - omega'_meas                  [rad/s^2]

(V, alpha, beta) come from the air-relative velocity of factors.air_data, so these factors tie airspeed
and wind to the IMU: they keep airspeed observable when the Pitot is gone. The model's parameters are the
aircraft file's Theta (dynamics.aircraft: linear in its parameters) plus optional learned corrections c of
its main terms (TwinModel, CORRECTIONS), a state the smoother estimates while the air data are healthy.
twin_rows gives both rows from one coefficient evaluation; the two factors and the smoother's stacked
keyframe factor (factors.keyframe) are built from it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from airtwin.dynamics.aircraft import COEFFICIENTS, REGRESSORS, Aircraft, regressor_jacobian, regressors
from airtwin.factors.custom import checked_factor
from airtwin.factors.kinematics import air_velocity, air_velocity_jacobians, airspeed_angles, cross

_CL, _CD, _CY, _Cl, _Cm, _Cn = (COEFFICIENTS.index(c) for c in ("CL", "CD", "CY", "Cl", "Cm", "Cn"))


#: The twin's coefficient corrections the estimator learns: (coefficient, regressor) terms of Theta, and
#: ("thrust", "") for the propeller. The intercepts and the main slopes of each equation: what a twin
#: 10-20 % off gets wrong that changes with the flight condition (speed, alpha, controls, rates).
CORRECTIONS = (("CL", "1"), ("CL", "alpha"), ("CL", "de"), ("CD", "1"), ("CD", "alpha"),
               ("CY", "1"), ("CY", "beta"), ("CY", "dr"),
               ("Cl", "1"), ("Cl", "beta"), ("Cl", "da"), ("Cl", "phat"),
               ("Cm", "1"), ("Cm", "alpha"), ("Cm", "de"), ("Cm", "qhat"),
               ("Cn", "1"), ("Cn", "beta"), ("Cn", "dr"), ("Cn", "rhat"), ("thrust", ""))
# each coefficient's intercept and the thrust: what a few minutes at one flight condition can tell apart
INTERCEPT_CORRECTIONS = tuple(c for c in CORRECTIONS if c[1] in ("1", ""))

# typical regressor magnitudes in flight: they size the correction of an intercept the file gives as 0
TYPICAL_REGRESSORS = {"1": 1.0, "alpha": 0.1, "alpha2": 0.01, "beta": 0.05, "phat": 0.02, "qhat": 0.01, "rhat": 0.02,
            "alphadot_hat": 0.005, "de": 0.05, "da": 0.05, "dr": 0.05, "df": 0.1}


class TwinModel:
    """The aircraft model the estimator believes in, with Jacobians wrt (V, alpha, beta) and wrt the
    coefficient corrections c (dimensionless, prior N(0, 1)):

        theta_jk' = theta_jk + s_jk c_i,   T' = T (1 + s_T c_T)

    with s_jk = uncertainty |theta_jk| (uncertainty: the twin's relative 1-sigma, e.g. 0.2), or, for an
    intercept the file gives as 0, uncertainty times the coefficient's other terms at typical regressor
    values; s_T = uncertainty."""

    def __init__(self, aircraft: Aircraft, uncertainty: float = 0.2, corrections=CORRECTIONS):
        self.aircraft = aircraft
        self.theta = aircraft.theta()
        g = aircraft.geometry
        self.S, self.b, self.c = g.S, g.b, g.c
        m = aircraft.mass
        self.mass = m.mass
        self.I = np.array([[m.Ixx, 0.0, -m.Ixz], [0.0, m.Iyy, 0.0], [-m.Ixz, 0.0, m.Izz]])
        self.I_inv = np.linalg.inv(self.I)
        self.prop = aircraft.propulsion
        typ = np.array([TYPICAL_REGRESSORS[r] for r in REGRESSORS])
        terms, scales, names, self.thrust_index = [], [], [], None
        for coef, reg in corrections:
            if coef == "thrust":
                self.thrust_index, self.thrust_scale = len(terms), uncertainty
                terms.append((-1, -1)); scales.append(uncertainty); names.append("thrust")
                continue
            j, k = COEFFICIENTS.index(coef), REGRESSORS.index(reg)
            th = self.theta[j, k]
            if th != 0.0:
                s = uncertainty * abs(th)
            elif reg == "1":
                s = uncertainty * float(np.abs(self.theta[j]) @ typ)
            else:
                continue  # a term the model does not have: nothing to correct
            if s > 0.0:
                terms.append((j, k)); scales.append(s); names.append(f"{coef}.{reg}")
        self.corrections = tuple(corrections)
        self.correction_names = tuple(names)   # c_i's term, "CL.alpha" (coefficient.regressor) or "thrust"
        self.n_corr = len(terms)
        self._cj = np.array([t[0] for t in terms], dtype=int)
        self._ck = np.array([t[1] for t in terms], dtype=int)
        self._cs = np.array(scales)
        self._aero = self._cj >= 0

    @property
    def correction_terms(self) -> list[tuple[int, int, float]]:
        """(coefficient row j, regressor k, scale s) of each correction c_i: theta_jk += s c_i [coefficient
        per unit c]; the thrust's is (-1, -1, s_T)."""
        return list(zip(self._cj.tolist(), self._ck.tolist(), self._cs.tolist()))

    def _coefficients(self, V, alpha, beta, omega, u, alphadot=0.0, corr=None):
        """C (6,), dC/d(V, alpha, beta) (6, 3) and dC/dc (6, n_corr)."""
        p, q, r = omega
        de, da, dr, thr, df = u
        phi = regressors(V, alpha, beta, p, q, r, de, da, dr, df, self.b, self.c, alphadot)
        theta = self.theta
        a = self._aero
        j, k, s = self._cj[a], self._ck[a], self._cs[a]
        if corr is not None:
            theta = theta.copy()
            theta[j, k] += s * np.asarray(corr)[a]
        C = theta @ phi
        dC = theta @ regressor_jacobian(V, alpha, p, q, r, self.b, self.c, alphadot)  # (6, 3)
        Dc = np.zeros((6, self.n_corr))
        Dc[j, np.flatnonzero(a)] = s * phi[k]
        return C, dC, Dc

    def evaluate(self, V, alpha, beta, omega, u, rho, alphadot=0.0, corr=None, prop_speed=None):
        """Specific force at the CG [m/s^2] and angular acceleration [rad/s^2] from one coefficient evaluation:
        (f, df/d(V, alpha, beta), df/dc, omega', d omega'/d(V, alpha, beta), d omega'/dc);
        u = (de, da, dr, throttle, df), corr: the corrections c (None: the file's model), alpha-dot [rad/s],
        prop_speed: the propellers' speeds [rad/s] (the propeller kind's input)."""
        C, dC, Dc = self._coefficients(V, alpha, beta, omega, u, alphadot, corr)
        ca, sa = math.cos(alpha), math.sin(alpha)
        CL, CD, CY = C[_CL], C[_CD], C[_CY]
        cf = np.array([-CD * ca + CL * sa, CY, -CD * sa - CL * ca])
        dcf = np.vstack([-dC[_CD] * ca + dC[_CL] * sa, dC[_CY], -dC[_CD] * sa - dC[_CL] * ca])
        dcf[0, 1] += CD * sa + CL * ca
        dcf[2, 1] += -CD * ca + CL * sa
        qS = 0.5 * rho * V * V * self.S
        dqS = rho * V * self.S
        T, dT = self.thrust(V, u[3], rho, prop_speed)
        Jcf = (qS / self.mass) * np.vstack([-Dc[_CD] * ca + Dc[_CL] * sa, Dc[_CY], -Dc[_CD] * sa - Dc[_CL] * ca])
        if self.thrust_index is not None:
            # relative to the whole thrust, every kind: a propeller's static ct0 term alone would be a looser
            # prior by T0 / T (3.6 for the DHC-6 at J = 1.2), and the learnt thrust drifts in an outage
            Jcf[0, self.thrust_index] = T * self.thrust_scale / self.mass
            if corr is not None:
                g = 1.0 + self.thrust_scale * corr[self.thrust_index]
                T, dT = T * g, dT * g
        f = (qS * cf + np.array([T, 0.0, 0.0])) / self.mass
        Jf = qS * dcf / self.mass
        Jf[:, 0] += dqS * cf / self.mass
        Jf[0, 0] += dT / self.mass
        scale = np.array([self.b, self.c, self.b])
        rows = [_Cl, _Cm, _Cn]
        cm = C[rows]
        M = qS * scale * cm
        dM = qS * scale[:, None] * dC[rows]
        dM[:, 0] += dqS * scale * cm
        w = np.asarray(omega, dtype=float)
        wdot = self.I_inv @ (M - cross(w, self.I @ w))
        return f, Jf, Jcf, wdot, self.I_inv @ dM, self.I_inv @ (qS * scale[:, None] * Dc[rows])

    def thrust(self, V: float, throttle: float, rho: float, prop_speed=None) -> tuple[float, float]:
        """T [N] and dT/dV [N/(m/s)] at fixed throttle or propeller speeds (the file's model, uncorrected)."""
        return self.prop.thrust_and_slope(throttle, V, rho, prop_speed)

    def specific_force(self, V, alpha, beta, omega, u, rho, corr=None, alphadot=0.0, prop_speed=None):
        """f at the CG [m/s^2] (3,), df/d(V, alpha, beta) (3, 3) and df/dc (3, n_corr);
        u = (de, da, dr, throttle, df), corr: the corrections c (None: the file's model), alpha-dot [rad/s]."""
        f, Jf, Jc, _, _, _ = self.evaluate(V, alpha, beta, omega, u, rho, alphadot, corr, prop_speed)
        return f, Jf, Jc

    def angular_acceleration(self, V, alpha, beta, omega, u, rho, alphadot=0.0, corr=None, prop_speed=None):
        """omega' [rad/s^2] (3,), d omega'/d(V, alpha, beta) (3, 3) and d omega'/dc (3, n_corr)."""
        _, _, _, wd, Jm, Jc = self.evaluate(V, alpha, beta, omega, u, rho, alphadot, corr, prop_speed)
        return wd, Jm, Jc


@dataclass(frozen=True)
class ImuSample:
    """What the twin factors take from the instruments at a keyframe: specific force at the IMU [m/s^2],
    body rate [rad/s] (the smoother passes the gyro mean: the gyro bias, ~1e-3 rad/s, enters only the
    rate regressors and lever-arm terms) and its derivative [rad/s^2], controls (de, da, dr [rad], throttle,
    flaps [rad]), air density [kg/m^3], the IMU lever arm [m], alpha-dot [rad/s] (0 if unknown) and the
    propellers' speeds [rad/s] (the propeller thrust model's input; empty for the other kinds)."""

    f_imu: tuple[float, float, float]
    omega: tuple[float, float, float]
    omega_dot: tuple[float, float, float]
    controls: tuple[float, float, float, float, float]
    rho: float
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    alphadot: float = 0.0
    prop_speed: tuple = ()


@dataclass(frozen=True)
class TwinRows:
    """The twin's six rows at one air-relative velocity: e = [e_F (m/s^2), e_M (rad/s^2)], D = de/du (6x3),
    Jc = de/dc (6 x n_corr); de/d(accelerometer bias) is [-(-I); 0] = [I; 0] (constant). tas [m/s]."""

    e: np.ndarray
    D: np.ndarray
    Jc: np.ndarray
    tas: float


def twin_rows(model: TwinModel, u: np.ndarray, s: ImuSample, corr=None, acc_bias=None) -> TwinRows:
    """The force and moment rows at the air-relative velocity u (body, CG) [m/s]:

        e_F = f_twin(V, alpha, beta, ...) - (f_imu - b_a - omega' x r - omega x (omega x r))    [m/s^2]
        e_M = omega'_twin(V, alpha, beta, ...) - omega'_meas                                     [rad/s^2]

    from one coefficient evaluation; corr: the coefficient corrections c (None: the file's model), acc_bias:
    the accelerometer bias b_a [m/s^2] (None: s.f_imu is already corrected)."""
    Va, alpha, beta, Ja = airspeed_angles(u)
    f, Jf, Jcf, wd, Jm, Jcm = model.evaluate(Va, alpha, beta, s.omega, s.controls, s.rho, s.alphadot, corr,
                                             s.prop_speed)
    om, omd, r = np.asarray(s.omega), np.asarray(s.omega_dot), np.asarray(s.lever_arm)
    f_imu = np.asarray(s.f_imu) if acc_bias is None else np.asarray(s.f_imu) - acc_bias
    f_cg = f_imu - cross(omd, r) - cross(om, cross(om, r))
    return TwinRows(np.concatenate([f - f_cg, wd - omd]), np.vstack([Jf @ Ja, Jm @ Ja]), np.vstack([Jcf, Jcm]), Va)


def _twin_factor(kx, kv, kw, kb, model: TwinModel, s: ImuSample, noise, kc, rows: slice) -> gtsam.CustomFactor:
    """A factor of the twin's rows[rows] (the force rows 0:3, the moment rows 3:6), with the accelerometer
    bias key kb (force) and the corrections' key kc when given."""
    n = rows.stop - rows.start

    def fn(values, jac):
        R, v, w = values.atPose3(kx).rotation().matrix(), values.atVector(kv), values.atVector(kw)
        u = air_velocity(R, v, w)
        ba = values.atConstantBias(kb).accelerometer() if kb is not None else None
        tw = twin_rows(model, u, s, values.atVector(kc) if kc is not None else None, ba)
        if not jac:
            return tw.e[rows], []
        Ht, Hv, Hw = air_velocity_jacobians(tw.D[rows], u, R)
        H = [np.hstack([Ht, np.zeros((n, 3))]), Hv, Hw]
        if kb is not None:  # e_F = ... + b_a: d e_F / d b_a = I (the gyro bias does not enter)
            H.append(np.hstack([np.eye(3), np.zeros((3, 3))]))
        return tw.e[rows], H + ([tw.Jc[rows]] if kc is not None else [])
    keys = [kx, kv, kw] + ([kb] if kb is not None else []) + ([kc] if kc is not None else [])
    dims = [6, 3, 3] + ([6] if kb is not None else []) + ([model.n_corr] if kc is not None else [])
    return checked_factor(noise, keys, dims, fn)


def twin_force_factor(kx, kv, kw, kb, model: TwinModel, s: ImuSample, noise, kc=None) -> gtsam.CustomFactor:
    """Force factor (twin_rows' e_F); with kc, the key of the corrections c (a Vector of model.n_corr)."""
    return _twin_factor(kx, kv, kw, kb, model, s, noise, kc, slice(0, 3))


def twin_moment_factor(kx, kv, kw, model: TwinModel, s: ImuSample, noise, kc=None) -> gtsam.CustomFactor:
    """Moment factor (twin_rows' e_M); with kc, the key of the corrections c."""
    return _twin_factor(kx, kv, kw, None, model, s, noise, kc, slice(3, 6))
