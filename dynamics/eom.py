"""6-DOF rigid-body equations of motion over a flat Earth, in a local NED frame.

State (17 floats, see STATE): position NED [m]; ground velocity in body axes (u, v, w) [m/s]; attitude
quaternion body -> NED (qw, qx, qy, qz); body rates (p, q, r) [rad/s]; actuator positions
(elevator, aileron, rudder [rad], throttle [0..1]).

    p_ned'  = R v_b
    v_b'    = (F_aero + F_thrust)/m + R^T g_ned - omega x v_b
    q'      = 1/2 q (x) [0, omega]
    omega'  = I^-1 (M - omega x I omega)
    delta'  = clip(BW (clip(delta_cmd) - delta), +-rate limit)       (first-order actuators)

Air-relative velocity v_r = v_b - R^T w_ned gives TAS, alpha = atan2(w_r, u_r), beta = asin(v_r / V).
Alpha-dot enters the aerodynamic model linearly, so the algebraic loop alpha-dot -> Z force -> w' ->
alpha-dot is solved in closed form. The wind is the mean wind at the current altitude (shear, continuous
within a step) plus turbulence and gusts held constant over the step (zero-order hold).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from airtwin.dynamics.aircraft import COEFFICIENTS, REGRESSORS, Aircraft
from airtwin.dynamics.atmosphere import Atmosphere
from airtwin.dynamics.config import ConfigError
from airtwin.dynamics.earth import G0

STATE = ("pn", "pe", "pd", "u", "v", "w", "qw", "qx", "qy", "qz", "p", "q", "r",
         "elevator", "aileron", "rudder", "throttle")
N_STATE = len(STATE)
N_RIGID = 13


class AirData(NamedTuple):
    """Flight quantities at one state, SI units, angles in rad."""

    fx: float           # specific force at the CG, body [m/s^2]
    fy: float
    fz: float
    pdot: float         # body angular acceleration [rad/s^2]
    qdot: float
    rdot: float
    tas: float          # true airspeed [m/s]
    alpha: float        # angle of attack [rad]
    beta: float         # sideslip [rad]
    alphadot: float     # [rad/s]
    qbar: float         # dynamic pressure 1/2 rho V^2 [Pa]
    p_static: float     # [Pa]
    temperature: float  # static air temperature [K]
    rho: float          # [kg/m^3]
    mach: float
    thrust: float       # [N]
    wn: float           # air-mass velocity NED [m/s]
    we: float
    wd: float


class DepartureError(RuntimeError):
    """The aircraft left the envelope the model is valid in (stall, ground, overspeed)."""


class Airframe:
    """Evaluates the equations of motion of one aircraft in one atmosphere (pure-Python hot path)."""

    def __init__(self, aircraft: Aircraft, atmosphere: Atmosphere = Atmosphere(), *,
                 frozen_thrust: float | None = None):
        """frozen_thrust [N]: if given, thrust is this constant (Nelson's assumption for linearisation)."""
        if aircraft.propulsion.needs_prop_speed and frozen_thrust is None:
            raise ConfigError(aircraft.name, "propulsion.kind", "'propeller' takes its thrust from measured "
                              "propeller speeds, which this simulator does not model: fly it with the JSBSim "
                              "engine (--engine jsbsim), or give a 'power' or 'thrust' propulsion")
        self.aircraft = aircraft
        self.atmosphere = atmosphere
        self.frozen_thrust = frozen_thrust
        m = aircraft.mass
        self.mass = m.mass
        self.Ixx, self.Iyy, self.Izz, self.Ixz = m.Ixx, m.Iyy, m.Izz, m.Ixz
        det = m.Ixx * m.Izz - m.Ixz ** 2
        # inverse of [[Ixx,0,-Ixz],[0,Iyy,0],[-Ixz,0,Izz]] (FRD product of inertia sign)
        self.iXX, self.iXZ, self.iZZ = m.Izz / det, m.Ixz / det, m.Ixx / det
        g = aircraft.geometry
        self.S, self.b, self.c = g.S, g.b, g.c
        # sparse parameter lists: per coefficient, (regressor index, theta); alpha-dot column kept apart
        iad = REGRESSORS.index("alphadot_hat")
        self.terms = []
        self.ad = []
        for coef in COEFFICIENTS:
            t = aircraft.aero.get(coef, {})
            self.terms.append(tuple((REGRESSORS.index(r), v) for r, v in t.items()
                                    if v != 0.0 and REGRESSORS.index(r) != iad))
            self.ad.append(t.get("alphadot_hat", 0.0))
        self.propulsion = aircraft.propulsion
        self.flaps = aircraft.controls.flaps
        cs = aircraft.controls
        self.surfaces = (cs.elevator, cs.aileron, cs.rudder, cs.throttle)

    def thrust(self, throttle: float, tas: float, rho: float) -> float:
        """Propulsion.thrust [N], or the frozen value when linearising under Nelson's assumptions."""
        if self.frozen_thrust is not None:
            return self.frozen_thrust
        return self.propulsion.thrust(throttle, tas, rho)

    def rigid_rates(self, x, de, da, dr, dt, wind_hold=(0.0, 0.0, 0.0), mean_wind=None,
                    alt0: float = 0.0, ground_alt: float = 0.0):
        """Derivative of the 13 rigid-body states and the AirData at state x (sequence of >= 13 floats).

        x: [pn, pe, pd, u, v, w, qw, qx, qy, qz, p, q, r, ...]; de, da, dr [rad], dt throttle [0..1];
        wind_hold: turbulence + gusts NED [m/s]; mean_wind: object with ned(alt_agl) and gradient(alt_agl)
        (dynamics.wind.MeanWind) or None; alt0: altitude of the NED origin [m]; ground_alt [m].
        """
        u, v, w = x[3], x[4], x[5]
        qw, qx, qy, qz = x[6], x[7], x[8], x[9]
        p, q, r = x[10], x[11], x[12]
        alt = alt0 - x[2]
        # R (body -> NED)
        ww, xx, yy, zz = qw * qw, qx * qx, qy * qy, qz * qz
        r00, r01, r02 = ww + xx - yy - zz, 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)
        r10, r11, r12 = 2.0 * (qx * qy + qw * qz), ww - xx + yy - zz, 2.0 * (qy * qz - qw * qx)
        r20, r21, r22 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), ww - xx - yy + zz
        vn = r00 * u + r01 * v + r02 * w
        ve = r10 * u + r11 * v + r12 * w
        vd = r20 * u + r21 * v + r22 * w
        # wind NED and its rate along the trajectory (shear only; the held part has zero rate)
        wn, we, wd = wind_hold
        gn = ge = gd = 0.0
        if mean_wind is not None:
            agl = alt - ground_alt
            mn, me, md = mean_wind.ned(agl)
            wn += mn; we += me; wd += md
            dn, de_, dd = mean_wind.gradient(agl)
            hdot = -vd
            gn, ge, gd = dn * hdot, de_ * hdot, dd * hdot
        # air-relative velocity, body
        wbx = r00 * wn + r10 * we + r20 * wd
        wby = r01 * wn + r11 * we + r21 * wd
        wbz = r02 * wn + r12 * we + r22 * wd
        ur, vr, wr = u - wbx, v - wby, w - wbz
        V = math.sqrt(ur * ur + vr * vr + wr * wr)
        if V < 1.0:
            raise DepartureError(f"airspeed {V:.2f} m/s: below the model's range")
        alpha = math.atan2(wr, ur)
        beta = math.asin(vr / V)
        rho, p_st, temp, a_snd = self.atmosphere.at(alt)
        qbar = 0.5 * rho * V * V
        # regressors (alpha-dot handled separately)
        b2v, c2v = self.b / (2.0 * V), self.c / (2.0 * V)
        phi = (1.0, alpha, alpha * alpha, beta, p * b2v, q * c2v, r * b2v, 0.0, de, da, dr, self.flaps)
        C = [sum(th * phi[i] for i, th in terms) for terms in self.terms]
        CL, CD, CY, Cl, Cm, Cn = C
        ca, sa = math.cos(alpha), math.sin(alpha)
        qS = qbar * self.S
        T = self.thrust(dt, V, rho)
        m = self.mass
        Fx = qS * (-CD * ca + CL * sa) + T
        Fy = qS * CY
        Fz = qS * (-CD * sa - CL * ca)
        # translational accelerations without alpha-dot, and the alpha-dot sensitivity of the force
        gx, gy, gz = G0 * r20, G0 * r21, G0 * r22  # R^T [0, 0, g]
        udot0 = Fx / m + gx - (q * w - r * v)
        vdot0 = Fy / m + gy - (r * u - p * w)
        wdot0 = Fz / m + gz - (p * v - q * u)
        # d/dt of v_r = v_b' + omega x w_b - R^T w_ned'
        wgx = r00 * gn + r10 * ge + r20 * gd
        wgy = r01 * gn + r11 * ge + r21 * gd
        wgz = r02 * gn + r12 * ge + r22 * gd
        urd0 = udot0 + (q * wbz - r * wby) - wgx
        wrd0 = wdot0 + (p * wby - q * wbx) - wgz
        vxz2 = ur * ur + wr * wr
        ad_CL, ad_CD, ad_CY, ad_Cl, ad_Cm, ad_Cn = self.ad
        k = qS * c2v / m  # force per unit alpha-dot per unit coefficient, over mass
        fxa = k * (-ad_CD * ca + ad_CL * sa)
        fza = k * (-ad_CD * sa - ad_CL * ca)
        alphadot0 = (ur * wrd0 - wr * urd0) / vxz2
        gain = (ur * fza - wr * fxa) / vxz2
        alphadot = alphadot0 / (1.0 - gain)
        if alphadot != 0.0 and (ad_CL or ad_CD or ad_CY):
            Fx += m * fxa * alphadot
            Fz += m * fza * alphadot
            Fy += qS * c2v * ad_CY * alphadot
        adh = alphadot * c2v
        Cl += ad_Cl * adh
        Cm += ad_Cm * adh
        Cn += ad_Cn * adh
        udot = Fx / m + gx - (q * w - r * v)
        vdot = Fy / m + gy - (r * u - p * w)
        wdot = Fz / m + gz - (p * v - q * u)
        # rotational
        qSb = qS * self.b
        L = qSb * Cl
        M = qS * self.c * Cm
        N = qSb * Cn
        Ixx, Iyy, Izz, Ixz = self.Ixx, self.Iyy, self.Izz, self.Ixz
        # omega x I omega with I = [[Ixx,0,-Ixz],[0,Iyy,0],[-Ixz,0,Izz]]
        hx = Ixx * p - Ixz * r
        hy = Iyy * q
        hz = Izz * r - Ixz * p
        tx = L - (q * hz - r * hy)
        ty = M - (r * hx - p * hz)
        tz = N - (p * hy - q * hx)
        pdot = self.iXX * tx + self.iXZ * tz
        qdot = ty / Iyy
        rdot = self.iXZ * tx + self.iZZ * tz
        # quaternion kinematics
        qwd = 0.5 * (-qx * p - qy * q - qz * r)
        qxd = 0.5 * (qw * p + qy * r - qz * q)
        qyd = 0.5 * (qw * q + qz * p - qx * r)
        qzd = 0.5 * (qw * r + qx * q - qy * p)
        rates = [vn, ve, vd, udot, vdot, wdot, qwd, qxd, qyd, qzd, pdot, qdot, rdot]
        air = AirData(Fx / m, Fy / m, Fz / m, pdot, qdot, rdot, V, alpha, beta, alphadot, qbar, p_st, temp,
                      rho, V / a_snd, T, wn, we, wd)
        return rates, air

    def actuator_rates(self, x, cmd):
        """First-order, rate-limited actuators: cmd = (de, da, dr, throttle) commands."""
        out = []
        for i, (s, c) in enumerate(zip(self.surfaces, cmd)):
            c = s.min if c < s.min else (s.max if c > s.max else c)
            d = s.bandwidth * (c - x[13 + i])
            rl = s.rate_limit
            out.append(-rl if d < -rl else (rl if d > rl else d))
        return out

    def rates(self, x, cmd, wind_hold, mean_wind, alt0, ground_alt):
        """Full 17-state derivative and the AirData at x."""
        rigid, air = self.rigid_rates(x, x[13], x[14], x[15], x[16], wind_hold, mean_wind, alt0, ground_alt)
        return rigid + self.actuator_rates(x, cmd), air

    def rk4_step(self, x, cmd, dt, wind_hold, mean_wind, alt0, ground_alt, wind_next=None):
        """One fixed RK4 step of length dt; returns (x_next, AirData at the start of the step).

        wind_hold is the unsteady wind (turbulence + gusts, NED [m/s]) at the step's start; with wind_next
        (at its end) it runs linearly across the step, else it is held. Held, a Dryden gust is a staircase
        whose steps the aircraft feels half a step late against the truth samples, which sensors and
        estimators join linearly; at 100 Hz that took Cl_beta 1 % off in identification in light turbulence.
        The quaternion is renormalised after the step (RK4 does not preserve its norm)."""
        w_mid = w_end = wind_hold
        if wind_next is not None:
            w_end = wind_next
            w_mid = tuple(0.5 * (a + b) for a, b in zip(wind_hold, wind_next))
        k1, air = self.rates(x, cmd, wind_hold, mean_wind, alt0, ground_alt)
        h2 = 0.5 * dt
        x2 = [a + h2 * b for a, b in zip(x, k1)]
        k2, _ = self.rates(x2, cmd, w_mid, mean_wind, alt0, ground_alt)
        x3 = [a + h2 * b for a, b in zip(x, k2)]
        k3, _ = self.rates(x3, cmd, w_mid, mean_wind, alt0, ground_alt)
        x4 = [a + dt * b for a, b in zip(x, k3)]
        k4, _ = self.rates(x4, cmd, w_end, mean_wind, alt0, ground_alt)
        h6 = dt / 6.0
        xn = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        n = math.sqrt(xn[6] ** 2 + xn[7] ** 2 + xn[8] ** 2 + xn[9] ** 2)
        xn[6] /= n; xn[7] /= n; xn[8] /= n; xn[9] /= n
        return xn, air
