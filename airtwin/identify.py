"""`airtwin identify LOGDIR [LOGDIR ...] -o aircraft.toml`: the digital twin's aerodynamic and thrust model
fitted to flight data by least squares (issue 7).

The air data come from the estimator without the twin (`--no-twin`, batch: Pitot, vanes and the
kinematics smoothed together), the forces and moments from the IMU:

    f_cg = f_imu - b_a - omega_dot x r - omega x (omega x r)                 specific force at the CG [m/s^2]
    Z:  m f_z / (qbar S) = -CD sin(alpha) - CL cos(alpha)
    X:  m f_x / (qbar S) = -CD cos(alpha) + CL sin(alpha) + T / (qbar S)       T = eta u (power: u = throttle
                                                                               P_max lapse / max(V, v_min))
    Y:  m f_y / (qbar S) = CY
    moments: I omega_dot + omega x I omega = qbar S [b Cl, c Cm, b Cn]

with every coefficient C_j = sum_k theta_jk phi_k (dynamics.aircraft.REGRESSORS) over the terms the prior
aircraft file has, plus an intercept. CL, CD and eta are fitted together (the Z and X rows of each
keyframe), CY, Cl, Cm, Cn each alone. Mass, inertia, geometry, lever arms and the propulsion's kind come
from the prior aircraft (`--aircraft`); only its structure is used of its coefficients.

Covariances: the residuals of a flight are coloured (turbulence, model error), so the ordinary
sigma^2 (X^T X)^-1 is too small; they are corrected for the residuals' autocorrelation (Morelli & Klein,
"Aircraft System Identification", 2006, ch. 5: Cov = (X^T X)^-1 [sum_k X^T R_k X shifted by k] (X^T X)^-1,
lags up to `max_lag`, with Bartlett weights so that it stays positive semi-definite: Newey-West). Keyframes whose residual is beyond `outlier_sigma` after a first fit are dropped
(counted) and the fit repeated. A parameter whose estimate is within `min_t` sigmas of zero, or whose
regressor is correlated with another's beyond `max_correlation`, is reported as not identifiable from
these data (excitation warnings).
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dynamics.aircraft import COEFFICIENTS, REGRESSORS, Aircraft, regressors
from dynamics.atmosphere import R_AIR, Atmosphere, pressure_altitude
from dynamics.earth import G0

log = logging.getLogger("airtwin.identify")

EQUATIONS = ("CL/CD/thrust", "CY", "Cl", "Cm", "Cn")


@dataclass(frozen=True)
class IdentifyConfig:
    """Settings of the fit; SI units."""

    min_airspeed: float = 25.0          # keyframes slower than this are left out [m/s]
    min_duration: float = 30.0          # a log with less usable flight than this is refused [s]
    outlier_sigma: float = 4.0          # after a first fit, rows beyond this many residual sigmas are dropped
    max_lag: float = 3.0                # residual autocorrelation lags in the covariance correction [s]
    min_t: float = 3.0                  # |theta| / sigma below this: not identified from these data
    max_correlation: float = 0.95       # two parameters' estimates correlated beyond this: not separable
    exclude: tuple[tuple[float, float], ...] = ()   # (t0, t1) windows of every log left out [s]


@dataclass
class Fit:
    """One equation's fit: parameter names, estimates, 1-sigma (coloured-residual corrected), the OLS
    sigma, R^2 per row type, rows used and dropped, and the measured and modelled rows (for plots)."""

    equation: str
    names: list[str]
    theta: np.ndarray
    sigma: np.ndarray
    sigma_ols: np.ndarray
    correlation: np.ndarray
    r2: dict[str, float]
    rows: int
    dropped: int
    t: np.ndarray
    measured: dict[str, np.ndarray]
    modelled: dict[str, np.ndarray]
    warnings: list[str]


@dataclass
class Samples:
    """The identification data of one log at its keyframes (arrays of length n)."""

    t: np.ndarray
    V: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    qbar: np.ndarray
    phi: np.ndarray          # (n, len(REGRESSORS))
    f: np.ndarray            # specific force at the CG, body (n, 3) [m/s^2]
    moment: np.ndarray       # aerodynamic moment about the CG, body (n, 3) [N m]
    thrust_u: np.ndarray     # thrust = eta * thrust_u (power kind) or thrust_max * thrust_u (thrust kind)
    segment: np.ndarray      # log index, so autocorrelations stay inside one log


class IdentifyError(ValueError):
    """Data that cannot give a fit (too few keyframes, no air data, no controls)."""


def samples_from_log(log_, aircraft: Aircraft, cfg: IdentifyConfig, segment: int = 0) -> Samples:
    """Run the estimator without the twin (batch) on the log and collect the regression data."""
    from graph.keyframes import static_temperature
    from graph.smoother import Estimator, EstimatorConfig

    if "controls" not in log_.streams:
        raise IdentifyError(f"{log_.folder}: no controls.csv: the control derivatives need the surfaces' deflections")
    if "pitot" not in log_.streams and "vanes" not in log_.streams:
        raise IdentifyError(f"{log_.folder}: no Pitot or vanes: identification needs measured air data")
    if "vanes" not in log_.streams:
        log.warning("%s: no vanes: alpha and beta come from the kinematics and the wind estimate alone, "
                    "so the coefficients' slopes in alpha and beta are weakly determined", log_.folder)
    est = Estimator(log_, aircraft, EstimatorConfig(use_twin=False, mode="batch", covariance=False))
    c = est.run().columns
    kfs = est.kfs
    n = len(kfs)
    keep = np.zeros(n, dtype=bool)
    m, g = aircraft.mass, aircraft.geometry
    I = np.array([[m.Ixx, 0.0, -m.Ixz], [0.0, m.Iyy, 0.0], [-m.Ixz, 0.0, m.Izz]])
    r_imu = est.arm["imu"]
    V, a, b = np.asarray(c["tas"]), np.asarray(c["alpha"]), np.asarray(c["beta"])
    t = np.asarray(c["t"])
    dt = float(np.median(np.diff(t))) if n > 1 else 0.1
    f_imu, omega, omega_dot = imu_at(log_, t)
    phi = np.zeros((n, len(REGRESSORS)))
    f = np.zeros((n, 3))
    mom = np.zeros((n, 3))
    qbar = np.zeros(n)
    u = np.zeros(n)
    ba = np.column_stack([c["ba_x"], c["ba_y"], c["ba_z"]])
    omega = omega - np.column_stack([c["bg_x"], c["bg_y"], c["bg_z"]])  # the estimated gyro bias out too
    roll, pitch = np.asarray(c["roll"]), np.asarray(c["pitch"])
    isa = Atmosphere()
    excluded = nonfinite = 0
    for i, kf in enumerate(kfs):
        if kf.controls is None or kf.p is None or kf.f_imu is None or not (V[i] >= cfg.min_airspeed):
            continue
        if not (kf.pitot or kf.alpha is not None):  # no air data at this keyframe (an outage)
            continue
        if any(t0 <= kf.t <= t1 for t0, t1 in cfg.exclude):
            excluded += 1
            continue
        T = static_temperature(kf, est.recovery, float(V[i]))
        if T is None:
            T = isa.at(float(pressure_altitude(kf.p)))[2]
        rho = kf.p / (R_AIR * T)
        de, da, dr, throttle, df = kf.controls
        om, omd = omega[i], omega_dot[i]
        f[i] = f_imu[i] - ba[i] - np.cross(omd, r_imu) - np.cross(om, np.cross(om, r_imu))
        alphadot = kinematic_alphadot(V[i], a[i], b[i], om, f[i], roll[i], pitch[i])
        phi[i] = regressors(V[i], a[i], b[i], om[0], om[1], om[2], de, da, dr, df, g.b, g.c, alphadot)
        mom[i] = I @ omd + np.cross(om, I @ om)
        qbar[i] = 0.5 * rho * V[i] ** 2
        p = aircraft.propulsion
        sigma_rho = rho / 1.225
        lapse = (sigma_rho - 0.117) / 0.883 if p.lapse == "gagg-ferrar" else (sigma_rho if p.lapse == "density" else 1.0)
        u[i] = throttle * lapse * (p.power_max / max(V[i], p.v_min) if p.kind == "power" else 1.0)
        keep[i] = bool(np.isfinite(phi[i]).all() and np.isfinite(f[i]).all() and np.isfinite(mom[i]).all()
                       and math.isfinite(qbar[i]) and math.isfinite(u[i]))
        if not keep[i]:
            nonfinite += 1
    if keep.sum() * dt < cfg.min_duration:
        raise IdentifyError(f"{log_.folder}: {keep.sum() * dt:.1f} s of keyframes with air data, controls and "
                            f"airspeed >= {cfg.min_airspeed:g} m/s: too few to identify from (at least "
                            f"{cfg.min_duration:g} s)")
    if excluded:
        log.info("%s: %d keyframes in excluded windows", log_.folder, excluded)
    if nonfinite:
        log.warning("%s: %d keyframes with a non-finite value (NaN or inf) left out", log_.folder, nonfinite)
    k = keep
    # a gap (outage, excluded window, bad rows) starts a new segment: residuals across it are no neighbours
    tk = t[k]
    seg = segment * 100000 + np.concatenate([[0], np.cumsum(np.diff(tk) > 1.5 * dt)])
    return Samples(tk, V[k], a[k], b[k], qbar[k], phi[k], f[k], mom[k], u[k], seg)


def kinematic_alphadot(V, alpha, beta, omega, f_cg, roll, pitch) -> float:
    """alphadot [rad/s] from the kinematics in a steady air mass: with the air-relative body velocity
    (u, v, w) = V (cos a cos b, sin b, sin a cos b) and its rate from the specific force and gravity,

        u' = f_x + g_x + r v - q w,  w' = f_z + g_z + q u - p v,  alphadot = (u w' - w u') / (u^2 + w^2)

    g_body = G0 (-sin theta, sin phi cos theta, cos phi cos theta). Less noisy than differencing alpha, and
    what an aerodynamic model's alphadot (downwash lag) term is fitted to: the gust's own rate is left out."""
    p, q, r = omega
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    u, v, w = V * ca * cb, V * sb, V * sa * cb
    gx, gz = -G0 * math.sin(pitch), G0 * math.cos(roll) * math.cos(pitch)
    ud = f_cg[0] + gx + r * v - q * w
    wd = f_cg[2] + gz + q * u - p * v
    return (u * wd - w * ud) / (u * u + w * w)


def imu_lags(meta: dict) -> tuple[float, float]:
    """The accelerometer's and gyro's output lag [s]: a first-order channel of bandwidth w [rad/s] lags
    by 1/w at low frequency (meta.toml's sensor configuration; 0 when the log does not say)."""
    out = []
    for ch in ("accel", "gyro"):
        try:
            bw = float(meta["sensors"]["config"]["imu"][ch]["bandwidth"])
        except (KeyError, TypeError, ValueError):
            bw = math.inf
        out.append(1.0 / bw if bw > 0 and math.isfinite(bw) else 0.0)
    return out[0], out[1]


def imu_at(log_, t: np.ndarray, slope_half: float = 0.05):
    """Specific force [m/s^2], rate [rad/s] and rate slope [rad/s^2] at times t, each channel read at
    t + its lag, so that they line up with the air data and controls (a 4 ms gyro lag took Cl_beta 3 %
    off); the slope over +-slope_half [s], as the keyframes'."""
    imu = log_.stream("imu")
    lag_a, lag_g = imu_lags(log_.meta)
    ti = np.asarray(imu["t"])
    f = np.column_stack([np.interp(t + lag_a, ti, imu[k]) for k in ("ax", "ay", "az")])
    w = lambda tt: np.column_stack([np.interp(tt, ti, imu[k]) for k in ("gx", "gy", "gz")])  # noqa: E731
    return f, w(t + lag_g), (w(t + lag_g + slope_half) - w(t + lag_g - slope_half)) / (2 * slope_half)


def concat(samples: list[Samples]) -> Samples:
    return Samples(*(np.concatenate([getattr(s, fld.name) for s in samples]) for fld in dataclasses.fields(Samples)))


def structure(aircraft: Aircraft) -> dict[str, list[str]]:
    """The terms fitted per coefficient: the prior's non-zero ones, plus the intercept."""
    out = {}
    for coef in COEFFICIENTS:
        terms = [r for r in REGRESSORS if aircraft.coefficient(coef, r) != 0.0]
        out[coef] = ["1"] + [r for r in terms if r != "1"]
    return out


def _coloured_cov(A: np.ndarray, r: np.ndarray, segment: np.ndarray, lags: int) -> np.ndarray:
    """(A^T A)^-1 S (A^T A)^-1, S = sum over lags |k| <= lags of w_k R_k sum_i a_i a_{i+k}^T within each
    segment (w_k = 1 - |k| / (lags + 1)); rows are time-ordered blocks of m rows (A: (n, m, p), r: (n, m))."""
    n, mrows, p = A.shape
    Af = A.reshape(n * mrows, p)
    Minv = np.linalg.inv(Af.T @ Af)
    S = np.zeros((p, p))
    for seg in np.unique(segment):
        sel = segment == seg
        As, rs = A[sel], r[sel]
        N = len(rs)
        for k in range(0, min(lags, N - 1) + 1):
            R = rs[:N - k].T @ rs[k:] / N        # (m, m): E[r_i r_{i+k}^T]
            # sum_i A_i^T R A_{i+k}
            term = np.einsum("iap,ab,ibq->pq", As[:N - k], R, As[k:])
            w = 1.0 - k / (lags + 1.0)  # Bartlett weights (Newey-West): the sum stays positive semi-definite
            S += term if k == 0 else w * (term + term.T)
    cov = Minv @ S @ Minv
    return 0.5 * (cov + cov.T)


def _solve(A: np.ndarray, y: np.ndarray, segment: np.ndarray, lags: int, outlier_sigma: float):
    """Least squares over blocks (A: (n, m, p), y: (n, m)); rows beyond outlier_sigma are dropped and the
    fit repeated, at most twice (a row dropped once may come back). A parameter no row excites is an
    IdentifyError naming its column index."""
    keep = np.ones(len(y), dtype=bool)
    for _ in range(2):
        Af, yf = A[keep].reshape(-1, A.shape[2]), y[keep].reshape(-1)
        theta, *_ = np.linalg.lstsq(Af, yf, rcond=None)
        res = y - A @ theta
        s = np.sqrt(np.mean(res[keep] ** 2, axis=0))
        new = np.all(np.abs(res) <= outlier_sigma * s, axis=1)
        if np.array_equal(new, keep):
            break
        keep = new
    Af, yf = A[keep].reshape(-1, A.shape[2]), y[keep].reshape(-1)
    if np.linalg.matrix_rank(Af) < Af.shape[1]:
        dead = [j for j in range(Af.shape[1]) if not np.any(Af[:, j])]
        raise IdentifyError("the data do not excite every term of the model (rank-deficient regression"
                            + (f"; columns {dead} are all zero" if dead else "") + "): fly more inputs, or "
                            "leave the term out of the prior aircraft")
    theta, *_ = np.linalg.lstsq(Af, yf, rcond=None)
    res = (y - A @ theta)[keep]
    dof = max(len(yf) - len(theta), 1)
    cov_ols = np.linalg.inv(Af.T @ Af) * float(res.reshape(-1) @ res.reshape(-1)) / dof
    cov = _coloured_cov(A[keep], res, segment[keep], lags)
    return theta, cov, cov_ols, keep


def _fit(equation, names, A, y, row_names, s: Samples, cfg: IdentifyConfig, rate: float) -> Fit:
    theta, cov, cov_ols, keep = _solve(A, y, s.segment, max(1, int(round(cfg.max_lag * rate))), cfg.outlier_sigma)
    sig = np.sqrt(np.maximum(np.diag(cov), np.diag(cov_ols)))  # never below the white-residual figure
    d = np.sqrt(np.diag(cov))
    corr = cov / np.outer(d, d)
    model = A @ theta
    r2, measured, modelled = {}, {}, {}
    for j, rn in enumerate(row_names):
        yy, mm = y[keep, j], model[keep, j]
        r2[rn] = float(1.0 - np.sum((yy - mm) ** 2) / max(np.sum((yy - yy.mean()) ** 2), 1e-30))
        measured[rn], modelled[rn] = y[:, j], model[:, j]
    warnings = []
    for i, nm in enumerate(names):
        if abs(theta[i]) < cfg.min_t * sig[i]:
            warnings.append(f"{nm} = {theta[i]:.4g} +- {sig[i]:.2g}: within {cfg.min_t:g} sigma of zero, not "
                            "identifiable from these data (more excitation on its axis, or leave it out)")
        for j in range(i + 1, len(names)):
            if abs(corr[i, j]) > cfg.max_correlation:
                warnings.append(f"{nm} and {names[j]}: estimates correlated {corr[i, j]:+.3f}: the data do not "
                                "separate them")
    return Fit(equation, names, theta, sig, np.sqrt(np.diag(cov_ols)), corr, r2, int(keep.sum()),
               int((~keep).sum()), s.t, measured, modelled, warnings)


def identify(samples: Samples, aircraft: Aircraft, cfg: IdentifyConfig = IdentifyConfig(),
             rate: float | None = None) -> tuple[Aircraft, list[Fit]]:
    """Fit every equation; returns the identified aircraft (the prior's mass, geometry and controls, the
    fitted coefficients with their 1-sigma in aero_sigma, the fitted thrust) and the fits."""
    st = structure(aircraft)
    if rate is None:  # keyframes per second, for the covariance's lags
        d = np.diff(samples.t)
        d = d[d > 0]
        rate = 1.0 / float(np.median(d)) if len(d) else 10.0
    m, g = aircraft.mass.mass, aircraft.geometry
    ca, sa = np.cos(samples.alpha), np.sin(samples.alpha)
    qS = samples.qbar * g.S
    n = len(samples.t)
    fits = []
    # CL, CD and the thrust: two rows per keyframe (Z, X), unknowns [theta_CL, theta_CD, eta or T_max]
    iL = [REGRESSORS.index(r) for r in st["CL"]]
    iD = [REGRESSORS.index(r) for r in st["CD"]]
    A = np.zeros((n, 2, len(iL) + len(iD) + 1))
    A[:, 0, :len(iL)] = -ca[:, None] * samples.phi[:, iL]
    A[:, 0, len(iL):-1] = -sa[:, None] * samples.phi[:, iD]
    A[:, 1, :len(iL)] = sa[:, None] * samples.phi[:, iL]
    A[:, 1, len(iL):-1] = -ca[:, None] * samples.phi[:, iD]
    A[:, 1, -1] = samples.thrust_u / qS
    y = np.column_stack([m * samples.f[:, 2] / qS, m * samples.f[:, 0] / qS])
    thrust_name = "propulsion.efficiency" if aircraft.propulsion.kind == "power" else "propulsion.thrust_max"
    names = [f"CL.{r}" for r in st["CL"]] + [f"CD.{r}" for r in st["CD"]] + [thrust_name]
    fits.append(_fit("CL/CD/thrust", names, A, y, ["Z force", "X force"], samples, cfg, rate))
    ref = {"CY": (m * samples.f[:, 1] / qS), "Cl": samples.moment[:, 0] / (qS * g.b),
           "Cm": samples.moment[:, 1] / (qS * g.c), "Cn": samples.moment[:, 2] / (qS * g.b)}
    for coef, yy in ref.items():
        idx = [REGRESSORS.index(r) for r in st[coef]]
        fits.append(_fit(coef, [f"{coef}.{r}" for r in st[coef]], samples.phi[:, idx][:, None, :], yy[:, None],
                         [coef], samples, cfg, rate))
    aero, aero_sigma = {}, {}
    prop = aircraft.propulsion
    for fit in fits:
        for nm, th, sg in zip(fit.names, fit.theta, fit.sigma):
            if nm.startswith("propulsion."):
                prop = _fitted_propulsion(prop, nm.split(".")[1], float(th), fit)
                continue
            c, r = nm.split(".")
            aero.setdefault(c, {})[r] = float(th)
            aero_sigma.setdefault(c, {})[r] = float(sg)
    ident = dataclasses.replace(aircraft, aero=aero, aero_sigma=aero_sigma, propulsion=prop,
                                uncertain=tuple(e for e in aircraft.uncertain
                                                if e.split(".")[1] in aero.get(e.split(".")[0], {})))
    return ident, fits


def _fitted_propulsion(prop, field: str, value: float, fit: Fit):
    """The propulsion with its fitted term. An efficiency above 1 means the prior's rated power is too
    low for the thrust the data show: the product eta P_max is what the fit knows, so P_max is scaled
    instead (warned). A non-positive thrust term cannot be used: the prior's is kept (warned)."""
    if value <= 0.0:
        fit.warnings.append(f"propulsion.{field} fitted as {value:.4g} (<= 0): the prior's value is kept; "
                            "the flight does not show the thrust (throttle too steady?)")
        return prop
    if field == "efficiency" and value > 1.0:
        fit.warnings.append(f"propulsion.efficiency fitted as {value:.3f} (> 1): power_max scaled by it instead "
                            f"({prop.power_max:.0f} -> {prop.power_max * value / prop.efficiency:.0f} W at "
                            f"efficiency {prop.efficiency:g})")
        return dataclasses.replace(prop, power_max=prop.power_max * value / prop.efficiency)
    return dataclasses.replace(prop, **{field: value})


def write_aircraft(path: str | Path, ident: Aircraft, fits: list[Fit], sources: list[str]) -> Path:
    """The identified aircraft as an aircraft TOML file (docs/aircraft.md): the prior's mass, geometry,
    controls; the fitted aero with aero_sigma; provenance in description and notes."""
    import tomli_w

    path = Path(path)
    a = ident
    fit_lines = [f"{fit.equation}: R^2 " + ", ".join(f"{k} {v:.3f}" for k, v in fit.r2.items())
                 + f", {fit.rows} keyframes ({fit.dropped} dropped as outliers)" for fit in fits]
    warn = [w for fit in fits for w in fit.warnings]
    data = {
        "name": a.name, "description": f"identified by airtwin identify from {', '.join(sources)}",
        "source": f"least squares on {sum(f.rows for f in fits[:1])} keyframes; prior structure and mass from "
                  f"{a.name}",
        "notes": "\n".join(fit_lines + (["excitation warnings:"] + warn if warn else [])) + "\n",
        "uncertain": list(a.uncertain), "reference_condition": dict(a.reference_condition),
        "mass": dataclasses.asdict(a.mass), "geometry": dataclasses.asdict(a.geometry),
        "propulsion": dataclasses.asdict(a.propulsion),
        "aero": {c: dict(t) for c, t in a.aero.items()},
        "aero_sigma": {c: dict(t) for c, t in a.aero_sigma.items()},
        "controls": _controls_dict(a),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(data))
    return path


def _controls_dict(a: Aircraft) -> dict:
    c = a.controls
    out = {k: dataclasses.asdict(getattr(c, k)) for k in ("elevator", "aileron", "rudder", "throttle")}
    out["flaps"] = c.flaps
    return out


def fit_report(fits: list[Fit], truth: Aircraft | None, out: Path) -> Path:
    """fit.md and fit.png beside the aircraft file: parameters with sigma (and truth when known), R^2, warnings,
    measured against modelled rows over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    rows = [(fit, rn) for fit in fits for rn in fit.measured]
    fig, axes = plt.subplots(len(rows), 1, figsize=(11, 1.7 * len(rows) + 0.6), sharex=True, constrained_layout=True)
    for ax, (fit, rn) in zip(np.atleast_1d(axes), rows):
        ax.plot(fit.t, fit.measured[rn], ".", ms=1.5, color="0.5", label="from the IMU and air data")
        ax.plot(fit.t, fit.modelled[rn], "-", lw=0.8, color="tab:blue", label="identified model")
        ax.set_ylabel(rn, fontsize=8)
        ax.set_title(f"{rn}: R^2 = {fit.r2[rn]:.3f}", fontsize=8, loc="left")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time [s] (logs in sequence)")
    fig.savefig(out / "fit.png", dpi=90)
    plt.close(fig)
    lines = ["# Identification fit", "", "| parameter | estimate | 1-sigma | OLS sigma | " + ("truth | error | error / sigma |"
             if truth else ""), "|---|---|---|---|" + ("---|---|---|" if truth else "")]
    for fit in fits:
        for nm, th, sg, so in zip(fit.names, fit.theta, fit.sigma, fit.sigma_ols):
            row = f"| {nm} | {th:.5g} | {sg:.3g} | {so:.3g} |"
            if truth is not None:
                tv = _truth_value(truth, nm)
                row += (f" {tv:.5g} | {(th - tv) / tv * 100 if tv else float('nan'):+.1f} % | {(th - tv) / sg:+.2f} |"
                        if tv is not None else " - | - | - |")
            lines.append(row)
    lines += ["", "| equation | rows | dropped | R^2 |", "|---|---|---|---|"]
    for fit in fits:
        lines.append(f"| {fit.equation} | {fit.rows} | {fit.dropped} | "
                     + ", ".join(f"{k} {v:.3f}" for k, v in fit.r2.items()) + " |")
    warn = [w for fit in fits for w in fit.warnings]
    lines += ["", "## Excitation warnings", ""] + ([f"- {w}" for w in warn] if warn else ["none"])
    lines += ["", "![measured against the identified model](fit.png)", ""]
    (out / "fit.md").write_text("\n".join(lines))
    return out / "fit.md"


def _truth_value(truth: Aircraft, name: str) -> float | None:
    if name.startswith("propulsion."):
        return float(getattr(truth.propulsion, name.split(".")[1]))
    c, r = name.split(".")
    return truth.coefficient(c, r)


def coefficient_errors(ident: Aircraft, truth: Aircraft, names) -> dict[str, tuple[float, float, float]]:
    """{coef.reg: (identified, truth, relative error)} for the named terms."""
    out = {}
    for nm in names:
        c, r = nm.split(".")
        tv = truth.coefficient(c, r)
        iv = ident.coefficient(c, r)
        out[nm] = (iv, tv, (iv - tv) / tv if tv else math.nan)
    return out
