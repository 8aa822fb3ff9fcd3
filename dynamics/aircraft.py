"""Aircraft description: mass, inertia, geometry, aerodynamic and propulsion models, control limits.

Aerodynamic model (linear in its parameters, so the same structure can be identified from data):

    C_j = sum_k theta_jk phi_k(x),   j in COEFFICIENTS,   phi in REGRESSORS

with the regressors phi = [1, alpha, alpha^2, beta, p b/2V, q c/2V, r b/2V, alphadot c/2V, de, da, dr, df].
CL and CD are in stability axes (lift normal to, drag along the velocity projected on the body x-z plane);
CY, Cl, Cm, Cn are body axes (FRD) about the centre of gravity. Body forces:

    X = qbar S (-CD cos(alpha) + CL sin(alpha)),  Y = qbar S CY,  Z = qbar S (-CD sin(alpha) - CL cos(alpha))
    L = qbar S b Cl,  M = qbar S c Cm,  N = qbar S b Cn

Control sign convention (all rad): elevator de > 0 trailing edge down (nose-down moment, Cm_de < 0);
aileron da > 0 right aileron trailing edge down / left up (left roll, Cl_da < 0); rudder dr > 0 trailing
edge left (nose-left moment, Cn_dr < 0); flaps df > 0 down. Throttle 0..1.

Propulsion (Propulsion.thrust): shaft power P = throttle P_max f(sigma) with the Gagg-Ferrar lapse
f = (sigma - 0.117)/0.883 (sigma = rho/rho0), thrust T = eta P / max(V, v_min) along body x through the CG;
or, for data sets that give a maximum thrust, T = throttle T_max f(sigma). No authoritative Navion propeller
data exists, so eta is a constant: a modelling assumption, stated in the aircraft files. Where the log
measures each propeller's speed (a tachometer, ESC telemetry), the "propeller" kind is the standard
fixed-pitch propeller model, T = sum_i rho n_i^2 D^4 C_T(J_i) with C_T = ct0 + ct1 J, J = V / (n D):
no engine model, no throttle curve and no engine lag. Every kind is linear in its parameters
(Propulsion.thrust_regressors), so airtwin identify fits them with the aerodynamics.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from airtwin.dynamics.config import angle, build, load_toml, resolve_file

REGRESSORS = ("1", "alpha", "alpha2", "beta", "phat", "qhat", "rhat", "alphadot_hat", "de", "da", "dr", "df")
COEFFICIENTS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
RHO0 = 1.225  # ISA sea-level density [kg/m^3]

DATA_DIR = Path(__file__).parent / "data" / "aircraft"


@dataclass(frozen=True)
class MassProperties:
    """mass [kg]; inertia about the CG in body axes [kg m^2] (Ixz is the product of inertia, FRD sign)."""

    mass: float
    Ixx: float
    Iyy: float
    Izz: float
    Ixz: float = 0.0

    def __post_init__(self):
        if self.mass <= 0 or self.Ixx <= 0 or self.Iyy <= 0 or self.Izz <= 0:
            raise ValueError("mass and principal inertias must be positive")
        if self.Ixx * self.Izz - self.Ixz ** 2 <= 0:
            raise ValueError("inertia matrix is not positive definite (Ixx Izz <= Ixz^2)")


@dataclass(frozen=True)
class Geometry:
    """Reference wing area S [m^2], span b [m], mean aerodynamic chord c [m]."""

    S: float
    b: float
    c: float

    def __post_init__(self):
        if min(self.S, self.b, self.c) <= 0:
            raise ValueError("S, b and c must be positive")


@dataclass(frozen=True)
class Propulsion:
    """Propulsion model, one of three kinds (thrust along body x through the CG, sigma = rho / rho0):

    "power":     T = power_max lapse(sigma) [(eta x + eta2 x^2) / max(V, v_min) + eta_v x / v_min]   [N]
                 (piston + propeller), x the engine's throttle: the lever through a first-order lag of
                 engine_lag; eta2 (the throttle-to-power map's curvature) and eta_v (the propulsive
                 efficiency rising with speed) are 0 for the plain rated-power model
    "thrust":    T = throttle * thrust_max * lapse(sigma)                               [N]  (data sets that give Tmax)
    "propeller": T = sum_i rho D^4 (ct0 n_i^2 + ct1 n_i V / D),  n_i = prop_speed_i / 2 pi [rev/s]
                 (fixed pitch, or a variable-pitch one on its stop; C_T(J) = ct0 + ct1 J; needs the measured
                 propeller speeds; the C_T(J) term in J^2 is rho V^2 D^2: the drag's intercept takes it)
    """

    power_max: float = 0.0      # sea-level rated shaft power [W] ("power")
    efficiency: float = 0.8     # propeller efficiency eta [-], constant (assumption)
    v_min: float = 15.0         # speed below which thrust stops growing (static-thrust limit) [m/s]
    lapse: str = "gagg-ferrar"  # "gagg-ferrar" ((sigma - 0.117)/0.883), "density" (sigma) or "none" (1)
    kind: str = "power"         # "power", "thrust" or "propeller"
    thrust_max: float = 0.0     # sea-level maximum thrust [N] ("thrust")
    diameter: float = 0.0       # propeller diameter D [m] ("propeller")
    ct0: float = 0.0            # static thrust coefficient C_T(0) [-] ("propeller")
    ct1: float = 0.0            # C_T slope in the advance ratio J [-] ("propeller"; < 0 for a real propeller,
                                # though fitted with the J^2 term folded into the drag it is an effective value)
    engines: int = 1            # number of propellers ("propeller": the engine stream has one speed per engine)
    efficiency2: float = 0.0    # eta2, the throttle's square [-] ("power")
    efficiency_speed: float = 0.0   # eta_v, thrust that does not fall as 1 / V [-] ("power")
    engine_lag: float = 0.0     # first-order lag from the throttle lever to the thrust [s] (every kind)

    KINDS = ("power", "thrust", "propeller")
    #: the fitted parameters of each kind: T = sum_k theta_k * thrust_regressors(...)_k
    TERMS = {"power": ("efficiency", "efficiency2", "efficiency_speed"), "thrust": ("thrust_max",),
             "propeller": ("ct0", "ct1")}

    def __post_init__(self):
        if self.kind not in self.KINDS:
            raise ValueError(f"kind must be 'power', 'thrust' or 'propeller', got {self.kind!r}")
        if self.kind == "power" and self.power_max <= 0:
            raise ValueError("a 'power' propulsion model needs power_max > 0")
        if self.kind == "thrust" and self.thrust_max <= 0:
            raise ValueError("a 'thrust' propulsion model needs thrust_max > 0")
        if self.kind == "propeller" and (self.diameter <= 0 or self.ct0 <= 0):
            raise ValueError("a 'propeller' propulsion model needs diameter > 0 and ct0 > 0")
        if not (isinstance(self.engines, int) and self.engines >= 1):
            raise ValueError(f"engines must be a whole number >= 1, got {self.engines!r}")
        if self.v_min <= 0 or not self.engine_lag >= 0:
            raise ValueError("need v_min > 0 and engine_lag >= 0")
        if self.efficiency2 == 0.0 and self.efficiency_speed == 0.0:
            if not 0 < self.efficiency <= 1:
                raise ValueError("need 0 < efficiency <= 1")
        elif not (self.efficiency + self.efficiency2 + self.efficiency_speed > 0
                  and all(math.isfinite(x) for x in (self.efficiency, self.efficiency2, self.efficiency_speed))):
            # a fitted map: its terms are effective values; full throttle must still give thrust
            raise ValueError("efficiency + efficiency2 + efficiency_speed must be > 0 (thrust at full throttle)")
        if self.lapse not in ("gagg-ferrar", "density", "none"):
            raise ValueError(f"lapse must be 'gagg-ferrar', 'density' or 'none', got {self.lapse!r}")

    def engine_throttle(self, x_prev: float, throttle: float, dt: float) -> float:
        """One step of dt [s] of the engine's throttle x [0..1] toward the lever held at `throttle` over the
        step: x + (1 - exp(-dt / engine_lag)) (throttle - x), exact; the lever itself without a lag."""
        if self.engine_lag <= 0.0:
            return throttle
        return x_prev + (1.0 - math.exp(-max(dt, 0.0) / self.engine_lag)) * (throttle - x_prev)

    def engine_throttles(self, t: np.ndarray, throttle: np.ndarray) -> np.ndarray:
        """engine_throttle over a stream of lever samples at times t [s], each held until the next (starting
        settled); a non-finite sample is held over."""
        throttle = np.asarray(throttle, dtype=float)
        if self.engine_lag <= 0.0 or len(throttle) == 0:
            return throttle.copy()
        out = np.empty_like(throttle)
        x = held = throttle[0]
        for i in range(len(throttle)):
            if i:
                x = self.engine_throttle(x, held, float(t[i] - t[i - 1]))
            if np.isfinite(throttle[i]):
                held = throttle[i]
            out[i] = x
        return out

    @property
    def needs_prop_speed(self) -> bool:
        """True when the thrust comes from the measured propeller speeds (the log's engine stream)."""
        return self.kind == "propeller"

    def _lapse(self, rho: float) -> float:
        sigma = rho / RHO0
        return (sigma - 0.117) / 0.883 if self.lapse == "gagg-ferrar" else (sigma if self.lapse == "density" else 1.0)

    def thrust_regressors(self, throttle: float, tas: float, rho: float,
                          prop_speed=None) -> tuple[np.ndarray, np.ndarray]:
        """(r, dr/dV): the regressors (len(TERMS[kind]),) with T = theta() . r [N], and their slopes in V
        [per m/s] at fixed throttle or propeller speed.

        power: r = P_max lapse (x / V*, x^2 / V*, x / v_min) [W s/m], V* = max(V, v_min), x the engine's
        throttle (the lever lagged by engine_lag: the caller's); thrust: r = throttle lapse [-];
        propeller: r = rho D^3 (D sum n_i^2, V sum n_i) [N] per unit C_T, n_i in rev/s."""
        if self.kind == "propeller":
            if prop_speed is None or len(prop_speed) == 0:
                raise ValueError("the 'propeller' thrust model needs the propellers' measured speeds "
                                 "(the flight log's engine stream)")
            n = np.asarray(prop_speed, dtype=float) / (2.0 * np.pi)
            D = self.diameter
            k = rho * D ** 3
            return np.array([k * D * float(np.sum(n * n)), k * tas * float(np.sum(n))]), np.array([0.0, k * float(np.sum(n))])
        lapse = self._lapse(rho)
        if self.kind == "thrust":
            return np.array([throttle * lapse]), np.zeros(1)
        k = self.power_max * lapse
        x, vs = throttle, max(tas, self.v_min)
        r = np.array([k * x / vs, k * x * x / vs, k * x / self.v_min])
        dr = np.array([-r[0] / tas, -r[1] / tas, 0.0]) if tas > self.v_min else np.zeros(3)
        return r, dr

    def theta(self) -> np.ndarray:
        """The kind's parameters, in TERMS order."""
        return np.array([getattr(self, f) for f in self.TERMS[self.kind]], dtype=float)

    def thrust(self, throttle: float, tas: float, rho: float, prop_speed=None) -> float:
        """Thrust [N] at throttle [0..1], true airspeed [m/s], density [kg/m^3] and, for the propeller
        kind, the propellers' speeds [rad/s] (one per engine)."""
        if self.kind == "propeller":
            return self.thrust_and_slope(throttle, tas, rho, prop_speed)[0]
        lapse = self._lapse(rho)
        if self.kind == "thrust":
            return throttle * self.thrust_max * lapse
        T = self.efficiency * throttle * self.power_max * lapse / (tas if tas > self.v_min else self.v_min)
        if self.efficiency2 or self.efficiency_speed:
            x = throttle
            T += self.power_max * lapse * (self.efficiency2 * x * x / max(tas, self.v_min)
                                           + self.efficiency_speed * x / self.v_min)
        return T

    def thrust_and_slope(self, throttle: float, tas: float, rho: float, prop_speed=None) -> tuple[float, float]:
        """T [N] and dT/dV [N/(m/s)] at fixed throttle (or fixed propeller speeds)."""
        if self.kind != "propeller":  # the simulator's own expressions, bit for bit
            T = self.thrust(throttle, tas, rho)
            if self.kind != "power" or tas <= self.v_min:
                return T, 0.0
            # the 1 / V part's slope; the eta_v part does not change with speed
            return T, -(T - self.power_max * self._lapse(rho) * self.efficiency_speed * throttle / self.v_min) / tas
        r, dr = self.thrust_regressors(throttle, tas, rho, prop_speed)
        th = self.theta()
        return float(th @ r), float(th @ dr)


@dataclass(frozen=True)
class Surface:
    """One control channel: deflection limits [rad] (throttle: 0..1), first-order actuator bandwidth
    [rad/s] and rate limit [rad/s or 1/s]."""

    min: float
    max: float
    bandwidth: float = 20.0
    rate_limit: float = 1.0471975511965976  # 60 deg/s

    def __post_init__(self):
        if not self.min < self.max or self.bandwidth <= 0 or self.rate_limit <= 0:
            raise ValueError("need min < max, bandwidth > 0, rate_limit > 0")


@dataclass(frozen=True)
class Throttle(Surface):
    """The throttle channel: 0..1, engine response as a first-order lag of 2 rad/s, 0.5 per second."""

    min: float = 0.0
    max: float = 1.0
    bandwidth: float = 2.0
    rate_limit: float = 0.5


def _deg(x):
    return x * 3.141592653589793 / 180.0


@dataclass(frozen=True)
class Controls:
    elevator: Surface = Surface(_deg(-25.0), _deg(25.0))
    aileron: Surface = Surface(_deg(-20.0), _deg(20.0))
    rudder: Surface = Surface(_deg(-25.0), _deg(25.0))
    throttle: Throttle = Throttle()
    flaps: float = angle(0.0)  # fixed flap setting [rad]


def _leverage(u: float, order: int) -> float:
    """sum_{k <= order} (2k + 1) P_k(u)^2: a polynomial least-squares fit's prediction variance at u, in
    half-widths from the middle of data spread evenly over [-1, 1], in units of sigma^2 / n."""
    v = 1.0 + 3.0 * u * u
    if order >= 2:
        v += 5.0 * (0.5 * (3.0 * u * u - 1.0)) ** 2
    return v


@dataclass(frozen=True)
class ModelError:
    """How far the aerodynamic and thrust model is off the aircraft it stands for, as a fit to flight data
    measured it (airtwin identify): each of the twin's rows' white-equivalent 1-sigma per keyframe at
    keyframe_rate, sqrt(var(r) x long-run variance ratio of r), r the fit's residual. A model error that
    persists for tau carries, per keyframe, the information of a white one 2 tau rate times larger in
    variance: with these sigmas the twin weighs through an air-data outage what it is worth.
    force_rms, moment_rms: the rows' rms at the estimator's estimate, each less its mean, on the flights
    whose replayed air-data loss calibrated these sigmas (airtwin identify's validation), with their air
    data: the yardstick for the same rows on the flight the estimator flies, whose own rms may say its
    model error is larger there (EstimatorConfig.twin_model_error_from_flight).
    tas_range, throttle_range: the fit's data's span (1st to 99th percentile) of true airspeed [m/s] and
    throttle [0..1], where these sigmas were measured: beyond it the twin extrapolates (extrapolation)."""

    force: tuple[float, float, float]    # specific force X, Y, Z [m/s^2]
    moment: tuple[float, float, float]   # angular acceleration L, M, N [rad/s^2]
    keyframe_rate: float = 10.0          # the rows' rate the sigmas are for [Hz]
    force_rms: tuple[float, float, float] | None = None    # [m/s^2]
    moment_rms: tuple[float, float, float] | None = None   # [rad/s^2]
    tas_range: tuple[float, float] | None = None           # [m/s]
    throttle_range: tuple[float, float] | None = None      # [-]

    def __post_init__(self):
        if not all(x > 0 for x in self.force + self.moment) or not self.keyframe_rate > 0:
            raise ValueError("model_error: every sigma and the keyframe rate must be > 0")
        if (self.force_rms is None) != (self.moment_rms is None):
            raise ValueError("model_error: force_rms and moment_rms come together, or neither")
        if self.force_rms is not None and not all(x > 0 for x in self.force_rms + self.moment_rms):
            raise ValueError("model_error: every rms must be > 0")
        for name in ("tas_range", "throttle_range"):
            r = getattr(self, name)
            if r is not None and not (len(r) == 2 and all(math.isfinite(x) for x in r) and r[0] < r[1]):
                raise ValueError(f"model_error: {name} must be [low, high] with low < high, got {list(r)}")

    @property
    def rms(self) -> np.ndarray | None:
        """The six rows' yardstick rms (force_rms [m/s^2], moment_rms [rad/s^2]); None: not known."""
        return None if self.force_rms is None else np.array(self.force_rms + self.moment_rms)

    def extrapolation(self, tas: float | None, throttle: float | None, throttle_order: int = 1,
                      min_half_span: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Each of the six rows' model-error scale [-] at tas [m/s] and throttle [-]: 1 inside the fit's
        data, beyond it the growth of a least-squares fit's prediction variance with its leverage. For a
        polynomial of order n in x fitted to data spread evenly over [m - h, m + h], the variance at
        u = |x - m| / h is sum_k (2k + 1) P_k(u)^2 (P_k Legendre): 1 + 3 u^2 (linear), + 5 ((3 u^2 - 1) / 2)^2
        (quadratic); the scale is its square root over its value at the edge (u = 1), so it is continuous
        there. The thrust's terms are the ones a throttle or speed beyond the data moves: the X-force row
        is scaled, by the larger of the two (throttle_order: the thrust model's order in the throttle).
        min_half_span: the least half-width h of the TAS [m/s] and throttle [-] spans: data that hardly
        vary (a throttle held by hand) do not make a span of their noise. tas or throttle None: not
        counted (a thrust model that does not take it)."""
        k = 1.0
        for x, r, order, h_min in ((tas, self.tas_range, 1, min_half_span[0]),
                                   (throttle, self.throttle_range, throttle_order, min_half_span[1])):
            if r is None or x is None or not math.isfinite(x):
                continue
            u = abs(x - 0.5 * (r[0] + r[1])) / max(0.5 * (r[1] - r[0]), h_min)
            if u > 1.0:
                k = max(k, math.sqrt(_leverage(u, order) / _leverage(1.0, order)))
        return np.array([k, 1.0, 1.0, 1.0, 1.0, 1.0])

    def at_rate(self, rate: float) -> tuple[np.ndarray, np.ndarray]:
        """(force, moment) 1-sigma for rows at rate [Hz]: the variance per row scales with the rows per
        correlation time."""
        k = (rate / self.keyframe_rate) ** 0.5
        return np.asarray(self.force) * k, np.asarray(self.moment) * k


@dataclass(frozen=True)
class Aircraft:
    """A complete aircraft description. `aero[coefficient][regressor]` holds the model's parameters."""

    name: str
    mass: MassProperties
    geometry: Geometry
    propulsion: Propulsion
    aero: dict[str, dict[str, float]]
    controls: Controls = Controls()
    description: str = ""
    source: str = ""
    notes: str = ""
    uncertain: tuple[str, ...] = ()  # "coefficient.regressor" entries whose value disagrees between sources
    reference_condition: dict[str, float] = field(default_factory=dict)  # e.g. {"tas": ..., "alt": ...}
    # 1-sigma of aero terms (an identified file gives them: airtwin identify); same layout as aero
    aero_sigma: dict[str, dict[str, float]] = field(default_factory=dict)
    model_error: ModelError | None = None  # the model's error as a fit measured it (None: not known)
    # what airtwin identify's replayed air-data loss measured (informational): tas_rmse [m/s], alpha_rmse_deg,
    # beta_rmse_deg, tas_max [m/s], duration_s, frozen_wind_tas_rmse [m/s], flights, and the scales of the
    # model error the replay calibrated: model_error_scale_longitudinal, model_error_scale_lateral
    validation: dict[str, float] = field(default_factory=dict)

    def __post_init__(self):
        for coef, terms in self.aero.items():
            if coef not in COEFFICIENTS:
                raise ValueError(f"aero.{coef}: unknown coefficient (expected one of {', '.join(COEFFICIENTS)})")
            for reg in terms:
                if reg not in REGRESSORS:
                    raise ValueError(f"aero.{coef}.{reg}: unknown regressor "
                                     f"(expected one of {', '.join(REGRESSORS)})")
        for coef, terms in self.aero_sigma.items():
            for reg, sg in terms.items():
                if coef not in self.aero or reg not in self.aero[coef]:
                    raise ValueError(f"aero_sigma.{coef}.{reg}: no such term in aero")
                if not sg >= 0:
                    raise ValueError(f"aero_sigma.{coef}.{reg}: a 1-sigma must be >= 0, got {sg}")
        for entry in self.uncertain:
            c, _, r = entry.partition(".")
            if c not in COEFFICIENTS or r not in REGRESSORS:
                raise ValueError(f"uncertain: {entry!r} is not 'coefficient.regressor'")

    def theta(self) -> np.ndarray:
        """The parameter matrix Theta (len(COEFFICIENTS), len(REGRESSORS)): C = Theta phi."""
        return np.array([[self.coefficient(c, r) for r in REGRESSORS] for c in COEFFICIENTS])

    def coefficient(self, coef: str, regressor: str) -> float:
        """theta for (coefficient, regressor); 0 when the file does not give it."""
        return self.aero.get(coef, {}).get(regressor, 0.0)

    def with_aero(self, **changes: dict[str, float]) -> "Aircraft":
        """A copy with some aero terms replaced, e.g. with_aero(CL={"qhat": 0.0})."""
        aero = {c: dict(t) for c, t in self.aero.items()}
        for coef, terms in changes.items():
            aero.setdefault(coef, {}).update(terms)
        return dataclasses.replace(self, aero=aero)

    def perturbed(self, seed: int, low: float = 0.10, high: float = 0.20, mass_error: float = 0.03) -> "Aircraft":
        """A deliberately imperfect twin: every aero term off by a seeded random fraction in [low, high]
        of either sign, the mass off by mass_error of a random sign."""
        rng = np.random.default_rng(seed)
        factors = {}
        for c in COEFFICIENTS:
            for r in REGRESSORS:
                if self.coefficient(c, r) != 0.0:
                    factors[f"{c}.{r}"] = 1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(low, high)
        return self.scaled(factors, 1.0 + rng.choice([-1.0, 1.0]) * mass_error)

    def scaled(self, factors: dict[str, float], mass_factor: float = 1.0) -> "Aircraft":
        """A copy with each aero term multiplied by factors['coef.regressor'] and the mass by mass_factor
        (used to build deliberately imperfect digital twins). Inertias are left as they are."""
        aero = {c: {r: v * factors.get(f"{c}.{r}", 1.0) for r, v in t.items()} for c, t in self.aero.items()}
        mass = dataclasses.replace(self.mass, mass=self.mass.mass * mass_factor)
        return dataclasses.replace(self, aero=aero, mass=mass)


def regressors(V: float, alpha: float, beta: float, p: float, q: float, r: float, de: float, da: float,
               dr: float, df: float, b: float, c: float, alphadot: float = 0.0) -> np.ndarray:
    """phi (len(REGRESSORS),) of the aerodynamic model; V [m/s], angles [rad], rates [rad/s], b, c [m]."""
    b2v, c2v = b / (2.0 * V), c / (2.0 * V)
    return np.array([1.0, alpha, alpha * alpha, beta, p * b2v, q * c2v, r * b2v, alphadot * c2v, de, da, dr, df])


def regressor_jacobian(V: float, alpha: float, p: float, q: float, r: float, b: float, c: float,
                       alphadot: float = 0.0) -> np.ndarray:
    """d phi / d (V, alpha, beta): shape (len(REGRESSORS), 3)."""
    J = np.zeros((len(REGRESSORS), 3))
    J[1, 1] = 1.0
    J[2, 1] = 2.0 * alpha
    J[3, 2] = 1.0
    J[4, 0] = -p * b / (2.0 * V * V)
    J[5, 0] = -q * c / (2.0 * V * V)
    J[6, 0] = -r * b / (2.0 * V * V)
    J[7, 0] = -alphadot * c / (2.0 * V * V)
    return J


def available_aircraft() -> list[str]:
    """Names of the aircraft files shipped with airtwin."""
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


def load_aircraft(name_or_path: str | Path) -> Aircraft:
    """Load a shipped aircraft by name (e.g. 'navion-nelson') or any aircraft TOML file by path."""
    path = resolve_file(name_or_path, DATA_DIR, "aircraft")
    data = load_toml(path)
    return build(Aircraft, data, path.name)
