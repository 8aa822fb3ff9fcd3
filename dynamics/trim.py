"""Trim (level, climbing, turning flight) and numerical linearisation with mode identification.

Trim solves for z = [alpha, elevator, throttle, phi, aileron, rudder, theta] at zero sideslip, still air and
yaw 0, such that the body accelerations and angular accelerations vanish and the flight-path angle is
gamma; in a turn the body rates are those of a steady yaw rate psidot:

    p = -psidot sin(theta),  q = psidot sin(phi) cos(theta),  r = psidot cos(phi) cos(theta)

Linearisation: central differences of the equations of motion in the state
x = [u, v, w, p, q, r, phi, theta] (body ground velocity [m/s], body rates [rad/s], Euler angles [rad]) with
controls held; heading and altitude are left out (a neutral heading mode, and the weak density mode
that the textbook tables ignore). Eigenvalues are named by their eigenvectors: longitudinal
(u, w, q, theta) or lateral (v, p, r, phi).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from airtwin.dynamics.aircraft import Aircraft
from airtwin.dynamics.atmosphere import Atmosphere
from airtwin.dynamics.earth import G0
from airtwin.dynamics.eom import Airframe
from airtwin.dynamics.rotations import quat_from_euler
from airtwin.errors import TrimError


@dataclass(frozen=True)
class TrimCondition:
    tas: float             # true airspeed [m/s]
    alt: float             # altitude [m]
    gamma: float = 0.0     # flight-path angle [rad], climb positive
    turn_rate: float = 0.0  # heading rate [rad/s], right turn positive


@dataclass(frozen=True)
class TrimResult:
    condition: TrimCondition
    alpha: float
    theta: float
    phi: float
    elevator: float
    aileron: float
    rudder: float
    throttle: float
    thrust: float          # [N]
    p: float
    q: float
    r: float
    residual: float        # norm of the scaled acceleration residual at the solution
    cl: float = 0.0        # lift coefficient at trim
    extra: dict = field(default_factory=dict)

    def state(self, yaw: float = 0.0, alt0: float | None = None) -> list[float]:
        """17-float simulator state at the trim point (NED origin at the aircraft, or alt0 given)."""
        V, a = self.condition.tas, self.alpha
        qw, qx, qy, qz = quat_from_euler(self.phi, self.theta, yaw)
        pd = 0.0 if alt0 is None else alt0 - self.condition.alt
        return [0.0, 0.0, pd, V * math.cos(a), 0.0, V * math.sin(a), qw, qx, qy, qz,
                self.p, self.q, self.r, self.elevator, self.aileron, self.rudder, self.throttle]

    def as_dict(self) -> dict:
        c = self.condition
        return {"tas": c.tas, "alt": c.alt, "gamma": c.gamma, "turn_rate": c.turn_rate,
                "alpha": self.alpha, "theta": self.theta, "phi": self.phi, "beta": 0.0,
                "elevator": self.elevator, "aileron": self.aileron, "rudder": self.rudder,
                "throttle": self.throttle, "thrust": self.thrust, "p": self.p, "q": self.q, "r": self.r,
                "cl": self.cl, "residual": self.residual}


def _euler_state(V, alpha, beta, phi, theta, p, q, r, de, da, dr, thr, alt):
    qw, qx, qy, qz = quat_from_euler(phi, theta, 0.0)
    return [0.0, 0.0, -alt, V * math.cos(alpha) * math.cos(beta), V * math.sin(beta),
            V * math.sin(alpha) * math.cos(beta), qw, qx, qy, qz, p, q, r, de, da, dr, thr]


def trim(aircraft: Aircraft, condition: TrimCondition, atmosphere: Atmosphere = Atmosphere()) -> TrimResult:
    """Trim `aircraft` at `condition`; raises TrimError if no solution within the control limits."""
    V, alt, gamma, psidot = condition.tas, condition.alt, condition.gamma, condition.turn_rate
    if not (math.isfinite(V) and V > 0):
        raise TrimError(f"airspeed must be positive, got {V}")
    try:
        atmosphere.at(alt)
    except ValueError as exc:
        raise TrimError(str(exc)) from None
    af = Airframe(aircraft, atmosphere)
    scale = np.array([G0, G0, G0, 1.0, 1.0, 1.0, 1.0])

    def rates_of(z):
        alpha, de, thr, phi, da, dr, theta = z
        p = -psidot * math.sin(theta)
        q = psidot * math.sin(phi) * math.cos(theta)
        r = psidot * math.cos(phi) * math.cos(theta)
        x = _euler_state(V, alpha, 0.0, phi, theta, p, q, r, de, da, dr, thr, alt)
        return af.rigid_rates(x, de, da, dr, thr), (p, q, r)

    def residual(z):
        (rates, air), _ = rates_of(z)
        climb = -rates[2] / V - math.sin(gamma)
        return np.array([rates[3], rates[4], rates[5], rates[10], rates[11], rates[12], climb]) / scale

    bank0 = math.atan(V * psidot / G0)
    z0 = np.array([0.05, 0.0, 0.5, bank0, 0.0, 0.0, 0.05 + gamma])
    try:
        sol = least_squares(residual, z0, xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    except Exception as exc:  # DepartureError and friends: the model left its range while searching
        raise TrimError(f"cannot trim {aircraft.name} at {V:.1f} m/s, {alt:.0f} m: {exc}") from None
    res = float(np.linalg.norm(sol.fun))
    alpha, de, thr, phi, da, dr, theta = (float(v) for v in sol.x)
    where = (f"{aircraft.name} at tas {V:.1f} m/s, alt {alt:.0f} m, gamma {math.degrees(gamma):.1f} deg, "
             f"turn rate {math.degrees(psidot):.2f} deg/s")
    if res > 1e-6:
        raise TrimError(f"cannot trim {where}: no equilibrium found (residual {res:.2e})")
    cs = aircraft.controls
    checks = (("elevator", de, cs.elevator), ("aileron", da, cs.aileron), ("rudder", dr, cs.rudder),
              ("throttle", thr, cs.throttle))
    for name, val, s in checks:
        if not s.min <= val <= s.max:
            unit = "" if name == "throttle" else " rad"
            hint = " (not enough power)" if name == "throttle" and val > s.max else ""
            raise TrimError(f"cannot trim {where}: needs {name} {val:.3f}{unit}, outside "
                            f"[{s.min:.3f}, {s.max:.3f}]{hint}")
    if abs(alpha) > math.radians(15):
        raise TrimError(f"cannot trim {where}: needs alpha {math.degrees(alpha):.1f} deg (beyond the "
                        "linear aerodynamic model's range, stall)")
    (rates, air), (p, q, r) = rates_of(sol.x)
    # lift from the aerodynamic body force (specific force less thrust), so every CL term counts
    m, ca, sa = aircraft.mass.mass, math.cos(alpha), math.sin(alpha)
    cl = m * (-air.fz * ca + (air.fx - air.thrust / m) * sa) / (air.qbar * aircraft.geometry.S)
    return TrimResult(condition, alpha, theta, phi, de, da, dr, thr, air.thrust, p, q, r, res, cl)


# ---------------------------------------------------------------- linearisation and modes

LIN_STATE = ("u", "v", "w", "p", "q", "r", "phi", "theta")
_LONG = (0, 2, 4, 7)
_LAT = (1, 3, 5, 6)


def _euler_rates(phi, theta, p, q, r):
    return (p + math.tan(theta) * (q * math.sin(phi) + r * math.cos(phi)),
            q * math.cos(phi) - r * math.sin(phi))


def linearize(aircraft: Aircraft, tr: TrimResult, atmosphere: Atmosphere = Atmosphere(),
              assumptions: str = "full") -> np.ndarray:
    """State matrix A (8x8, order LIN_STATE) at trim `tr`.

    assumptions="full": the 6-DOF model as simulated. "nelson": Nelson's textbook simplifications, i.e.
    thrust independent of airspeed (frozen at its trim value) and Z_q = 0 (CL_q dropped from the lift).
    """
    if assumptions == "nelson":
        af = Airframe(aircraft.with_aero(CL={"qhat": 0.0}), atmosphere, frozen_thrust=tr.thrust)
    elif assumptions == "full":
        af = Airframe(aircraft, atmosphere)
    else:
        raise ValueError(f"assumptions must be 'full' or 'nelson', got {assumptions!r}")
    V, a, alt = tr.condition.tas, tr.alpha, tr.condition.alt
    x0 = np.array([V * math.cos(a), 0.0, V * math.sin(a), tr.p, tr.q, tr.r, tr.phi, tr.theta])

    def f(x):
        u, v, w, p, q, r, phi, theta = x
        qw, qx, qy, qz = quat_from_euler(phi, theta, 0.0)
        s = [0.0, 0.0, -alt, u, v, w, qw, qx, qy, qz, p, q, r]
        rates, _ = af.rigid_rates(s, tr.elevator, tr.aileron, tr.rudder, tr.throttle)
        return np.array([rates[3], rates[4], rates[5], rates[10], rates[11], rates[12],
                         *_euler_rates(phi, theta, p, q, r)])

    A = np.empty((8, 8))
    steps = np.array([1e-4 * V, 1e-4 * V, 1e-4 * V, 1e-5, 1e-5, 1e-5, 1e-6, 1e-6])
    for j in range(8):
        dx = np.zeros(8)
        dx[j] = steps[j]
        A[:, j] = (f(x0 + dx) - f(x0 - dx)) / (2 * steps[j])
    return A


@dataclass(frozen=True)
class Mode:
    name: str
    eigenvalue: complex
    wn: float           # natural frequency |lambda| [rad/s]
    zeta: float         # damping ratio -Re(lambda)/|lambda| (1 or -1 for a real root)
    tau: float          # time constant -1/Re(lambda) [s]; negative means divergent
    period: float | None  # 2 pi / Im(lambda) [s] for an oscillation

    def as_dict(self) -> dict:
        return {"name": self.name, "eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag],
                "wn": self.wn, "zeta": self.zeta, "tau": self.tau, "period": self.period}


def modes(A: np.ndarray, tas: float) -> list[Mode]:
    """Name the eigenvalues of A: short period, phugoid, dutch roll, roll, spiral (others numbered)."""
    lam, vec = np.linalg.eig(A)
    scale = np.array([1 / tas, 1 / tas, 1 / tas, 1, 1, 1, 1, 1])[:, None]
    v = np.abs(vec * scale)
    lon = [i for i in range(len(lam)) if v[_LONG, i].sum() >= v[_LAT, i].sum()]
    lat = [i for i in range(len(lam)) if i not in lon]

    def pairs(idx):
        cplx = sorted({(round(abs(lam[i]), 9), i) for i in idx if lam[i].imag > 1e-9})
        real = sorted((abs(lam[i].real), i) for i in idx if abs(lam[i].imag) <= 1e-9)
        return [i for _, i in cplx], [i for _, i in real]

    named: list[tuple[str, int]] = []
    lc, lr = pairs(lon)
    if len(lc) == 2:
        named += [("short period", lc[1]), ("phugoid", lc[0])]
    else:
        named += [(f"longitudinal oscillation {k + 1}", i) for k, i in enumerate(lc)]
        named += [(f"longitudinal real {k + 1}", i) for k, i in enumerate(lr)]
    ac, ar = pairs(lat)
    if len(ac) == 1 and len(ar) == 2:
        named += [("dutch roll", ac[0]), ("roll", ar[1]), ("spiral", ar[0])]
    else:
        named += [(f"lateral oscillation {k + 1}", i) for k, i in enumerate(ac)]
        named += [(f"lateral real {k + 1}", i) for k, i in enumerate(ar)]
    out = []
    for name, i in named:
        lm = complex(lam[i])
        wn = abs(lm)
        zeta = -lm.real / wn if wn > 0 else 0.0
        tau = -1.0 / lm.real if lm.real != 0 else math.inf
        period = 2 * math.pi / lm.imag if lm.imag > 1e-9 else None
        out.append(Mode(name, lm, wn, zeta, tau, period))
    return out
