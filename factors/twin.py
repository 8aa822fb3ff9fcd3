"""Digital-twin factors: the aircraft's aerodynamic model as a virtual sensor.

Force (keys X pose, V velocity, W wind, B IMU bias):

    e_F = (qbar S / m) [C_X, C_Y, C_Z](V, alpha, beta, rates, controls) + [T(V, throttle, rho) / m, 0, 0]
          - (f_imu - b_a - omega' x r - omega x (omega x r))                                    [m/s^2]

    C_X = -C_D cos(alpha) + C_L sin(alpha),  C_Z = -C_D sin(alpha) - C_L cos(alpha),  C = Theta phi

Moment (keys X, V, W):

    e_M = I^-1 (qbar S [b C_l, c C_m, b C_n] - omega x I omega) - omega'_meas                  [rad/s^2]

(V, alpha, beta) come from the air-relative velocity of factors.air_data, so these factors tie airspeed
and wind to the IMU: they keep airspeed observable when the Pitot is gone. The model's parameters are the
aircraft file's Theta (dynamics.aircraft: linear in its parameters); an estimator that learns corrections
can pass a corrected aircraft (Aircraft.scaled / with_aero) without changing these factors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from dynamics.aircraft import COEFFICIENTS, Aircraft, regressor_jacobian, regressors

from .air_data import _states, air_velocity, airspeed_angles, cross
from .custom import checked_factor

_CL, _CD, _CY, _Cl, _Cm, _Cn = (COEFFICIENTS.index(c) for c in ("CL", "CD", "CY", "Cl", "Cm", "Cn"))


class TwinModel:
    """The aircraft model the estimator believes in, with Jacobians wrt (V, alpha, beta)."""

    def __init__(self, aircraft: Aircraft):
        self.aircraft = aircraft
        self.theta = aircraft.theta()
        g = aircraft.geometry
        self.S, self.b, self.c = g.S, g.b, g.c
        m = aircraft.mass
        self.mass = m.mass
        self.I = np.array([[m.Ixx, 0.0, -m.Ixz], [0.0, m.Iyy, 0.0], [-m.Ixz, 0.0, m.Izz]])
        self.I_inv = np.linalg.inv(self.I)
        self.prop = aircraft.propulsion

    def _coefficients(self, V, alpha, beta, omega, u, alphadot=0.0):
        p, q, r = omega
        de, da, dr, thr, df = u
        phi = regressors(V, alpha, beta, p, q, r, de, da, dr, df, self.b, self.c, alphadot)
        C = self.theta @ phi
        dC = self.theta @ regressor_jacobian(V, alpha, p, q, r, self.b, self.c, alphadot)  # (6, 3)
        return C, dC

    def thrust(self, V: float, throttle: float, rho: float) -> tuple[float, float]:
        """T [N] and dT/dV [N/(m/s)]."""
        pr = self.prop
        T = pr.thrust(throttle, V, rho)
        dT = -T / V if pr.kind == "power" and V > pr.v_min else 0.0
        return T, dT

    def specific_force(self, V, alpha, beta, omega, u, rho):
        """f at the CG [m/s^2] (3,) and df/d(V, alpha, beta) (3, 3); u = (de, da, dr, throttle, df)."""
        C, dC = self._coefficients(V, alpha, beta, omega, u)
        ca, sa = math.cos(alpha), math.sin(alpha)
        CL, CD, CY = C[_CL], C[_CD], C[_CY]
        cf = np.array([-CD * ca + CL * sa, CY, -CD * sa - CL * ca])
        dcf = np.vstack([-dC[_CD] * ca + dC[_CL] * sa, dC[_CY], -dC[_CD] * sa - dC[_CL] * ca])
        dcf[0, 1] += CD * sa + CL * ca
        dcf[2, 1] += -CD * ca + CL * sa
        qS = 0.5 * rho * V * V * self.S
        T, dT = self.thrust(V, u[3], rho)
        f = (qS * cf + np.array([T, 0.0, 0.0])) / self.mass
        J = qS * dcf / self.mass
        J[:, 0] += rho * V * self.S * cf / self.mass
        J[0, 0] += dT / self.mass
        return f, J

    def angular_acceleration(self, V, alpha, beta, omega, u, rho, alphadot=0.0):
        """omega' [rad/s^2] (3,) and d omega'/d(V, alpha, beta) (3, 3)."""
        C, dC = self._coefficients(V, alpha, beta, omega, u, alphadot)
        qS = 0.5 * rho * V * V * self.S
        scale = np.array([self.b, self.c, self.b])
        cm = C[[_Cl, _Cm, _Cn]]
        M = qS * scale * cm
        dM = qS * scale[:, None] * dC[[_Cl, _Cm, _Cn]]
        dM[:, 0] += rho * V * self.S * scale * cm
        w = np.asarray(omega, dtype=float)
        wdot = self.I_inv @ (M - cross(w, self.I @ w))
        return wdot, self.I_inv @ dM


@dataclass(frozen=True)
class ImuSample:
    """What the twin factors take from the instruments at a keyframe: specific force at the IMU [m/s^2],
    body rate [rad/s] (the smoother passes the gyro mean: the gyro bias, ~1e-3 rad/s, enters only the
    rate regressors and lever-arm terms) and its derivative [rad/s^2], controls (de, da, dr [rad], throttle,
    flaps [rad]), air density [kg/m^3], the IMU lever arm [m] and alpha-dot [rad/s] (0 if unknown)."""

    f_imu: tuple[float, float, float]
    omega: tuple[float, float, float]
    omega_dot: tuple[float, float, float]
    controls: tuple[float, float, float, float, float]
    rho: float
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    alphadot: float = 0.0


def force_error(model: TwinModel, R, v, w, acc_bias, s: ImuSample):
    """e_F (3,) and its Jacobians wrt dtheta, v, w (3x3 each) and the accelerometer bias (3x3)."""
    vr, Jt, Jv, Jw = air_velocity(R, v, w)
    V, alpha, beta, Ja = airspeed_angles(vr)
    f, Jf = model.specific_force(V, alpha, beta, s.omega, s.controls, s.rho)
    om, omd, r = (np.asarray(x, dtype=float) for x in (s.omega, s.omega_dot, s.lever_arm))
    f_cg = np.asarray(s.f_imu) - np.asarray(acc_bias) - cross(omd, r) - cross(om, cross(om, r))
    A = Jf @ Ja
    return f - f_cg, A @ Jt, A @ Jv, A @ Jw, np.eye(3)


def twin_force_factor(kx, kv, kw, kb, model: TwinModel, s: ImuSample, noise) -> gtsam.CustomFactor:
    def fn(values, jac):
        R, v, w = _states(values, kx, kv, kw)
        bias = values.atConstantBias(kb)
        e, Jt, Jv, Jw, Jb = force_error(model, R, v, w, bias.accelerometer(), s)
        if not jac:
            return e, []
        return e, [np.hstack([Jt, np.zeros((3, 3))]), Jv, Jw, np.hstack([Jb, np.zeros((3, 3))])]
    return checked_factor(noise, [kx, kv, kw, kb], [6, 3, 3, 6], fn)


def moment_error(model: TwinModel, R, v, w, s: ImuSample):
    vr, Jt, Jv, Jw = air_velocity(R, v, w)
    V, alpha, beta, Ja = airspeed_angles(vr)
    wd, Jm = model.angular_acceleration(V, alpha, beta, s.omega, s.controls, s.rho, s.alphadot)
    A = Jm @ Ja
    return wd - np.asarray(s.omega_dot), A @ Jt, A @ Jv, A @ Jw


def twin_moment_factor(kx, kv, kw, model: TwinModel, s: ImuSample, noise) -> gtsam.CustomFactor:
    def fn(values, jac):
        R, v, w = _states(values, kx, kv, kw)
        e, Jt, Jv, Jw = moment_error(model, R, v, w, s)
        return e, ([np.hstack([Jt, np.zeros((3, 3))]), Jv, Jw] if jac else [])
    return checked_factor(noise, [kx, kv, kw], [6, 3, 3], fn)
