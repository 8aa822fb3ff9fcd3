"""JSBSim's own small-perturbation derivatives, and an identified twin's coefficients against them.

    python benchmarks/jsbsim_derivatives.py --model c182 [--alt 500] [--tas 53.6] [--twin FILE ...]

JSBSim trims the model in level flight at alt [m] and tas [m/s]; its aerodynamic forces and moments about
the CG (forces/f*-aero-lbs, moments/*-aero-lbsft) are differenced about the trim, in the project's
coefficients (CL and CD in stability axes, CY in body axes; Cl, Cm, Cn about the CG over b, c, b):

- alpha, beta, p, q, r: by JSBSim's own initialisation (run_ic evaluates the models without integrating)
  at +-0.01 rad (rad/s); the rates as phat = p b / 2V, qhat = q c / 2V, rhat = r b / 2V. The alpha-rate
  terms that run_ic's unbalanced state moves (CLadot, Cmadot) are taken out.
- de, da, dr: the command nudged by +-0.05 with the integration suspended, against the surface's position
  (da = (right - left) / 2, the project's sign). Where the model's surface does not move that way (an
  actuator that needs time: c172x's elevator), "-".

A twin file's coefficients are what its data identify with the file's mass and inertia (the force
coefficient times qbar S / m, the moment's times qbar S L / I): they are scaled to the JSBSim model's mass
and inertia before the comparison, z = (twin - JSBSim) / the twin's 1-sigma (aero_sigma). "claimed": the
fit did not say "not identified" for the term (the file's notes). An honest fit has |z| <= 2 where it
claims. alphadot_hat and the intercepts are not compared; CD's slope is CD.alpha + 2 CD.alpha2 alpha.
"""
import argparse
import math
import re

import numpy as np
from _machine import machine

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.earth import G0
from airtwin.dynamics.jsbsim_engine import FT, LBF, PSF, SLUG_FT2, _fdm

COEFS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
STATES = (("alpha", "ic/alpha-deg"), ("beta", "ic/beta-deg"), ("phat", "ic/p-rad_sec"), ("qhat", "ic/q-rad_sec"),
          ("rhat", "ic/r-rad_sec"))
CONTROLS = (("de", "fcs/elevator-cmd-norm"), ("da", "fcs/aileron-cmd-norm"), ("dr", "fcs/rudder-cmd-norm"))


def jsbsim_derivatives(model: str, alt: float, tas: float) -> tuple[dict, dict]:
    """({(coefficient, regressor): value}, {mass [kg], Ixx, Iyy, Izz [kg m^2], alpha [rad]})."""
    f = _fdm(model, 1.0 / 120.0)
    f["ic/h-sl-ft"], f["ic/vt-fps"], f["ic/psi-true-deg"] = alt / FT, tas / FT, 0.0
    f.run_ic()
    f["propulsion/set-running"] = -1
    f.run()
    f.do_trim(1)
    S, b, c = f["metrics/Sw-sqft"] * FT * FT, f["metrics/bw-ft"] * FT, f["metrics/cbarw-ft"] * FT
    ref = [b, c, b]

    def coefs():
        a, qS = f["aero/alpha-rad"], f["aero/qbar-psf"] * PSF * S
        X, Y, Z = (f[f"forces/fb{k}-aero-lbs"] * LBF for k in "xyz")
        mom = [f[f"moments/{k}-aero-lbsft"] * LBF * FT for k in "lmn"]
        return np.array([(-Z * math.cos(a) + X * math.sin(a)) / qS, (-X * math.cos(a) - Z * math.sin(a)) / qS, Y / qS]
                        + [m / (qS * L) for m, L in zip(mom, ref)])

    def surfaces():
        return np.array([f["fcs/elevator-pos-rad"], 0.5 * (f["fcs/right-aileron-pos-rad"] - f["fcs/left-aileron-pos-rad"]),
                         f["fcs/rudder-pos-rad"]])

    def adot_part():   # the alpha-rate terms' share of CL and Cm
        qS, out = f["aero/qbar-psf"] * PSF * S, np.zeros(6)
        for name, j, L in (("CLadot", 0, None), ("Cmadot", 4, c)):
            try:
                v = f[f"aero/coefficient/{name}"] * LBF
            except KeyError:
                continue
            out[j] = v / qS if L is None else v * FT / (qS * L)
        return out

    out = {}
    f.suspend_integration()   # controls first, from the trim itself
    for i, (reg, cmd) in enumerate(CONTROLS):
        c0, res = f[cmd], []
        for sgn in (1.0, -1.0):
            f[cmd] = c0 + sgn * 0.05
            for _ in range(600):
                f.run()
            res.append((surfaces()[i], coefs()))
        f[cmd] = c0
        for _ in range(600):
            f.run()
        moved = res[0][0] - res[1][0]
        for j, cf in enumerate(COEFS):
            out[(cf, reg)] = (res[0][1][j] - res[1][1][j]) / moved if abs(moved) > 1e-5 else float("nan")
    f.resume_integration()
    st = {k: f[k] for k in ("aero/alpha-deg", "aero/beta-deg", "attitude/theta-deg", "attitude/phi-deg")}
    alpha0 = math.radians(st["aero/alpha-deg"])

    def at(prop=None, value=0.0):
        f["ic/h-sl-ft"], f["ic/vt-fps"] = alt / FT, tas / FT
        f["ic/alpha-deg"], f["ic/beta-deg"] = st["aero/alpha-deg"], st["aero/beta-deg"]
        f["ic/theta-deg"], f["ic/phi-deg"] = st["attitude/theta-deg"], st["attitude/phi-deg"]
        f["ic/p-rad_sec"] = f["ic/q-rad_sec"] = f["ic/r-rad_sec"] = 0.0
        if prop is not None:
            f[prop] = f[prop] + (math.degrees(value) if prop.endswith("-deg") else value)
        f.run_ic()
        return coefs() - adot_part()

    d = 0.01
    for reg, prop in STATES:
        scale = {"phat": b / (2 * tas), "qhat": c / (2 * tas), "rhat": b / (2 * tas)}.get(reg, 1.0)
        dc = (at(prop, d) - at(prop, -d)) / (2 * d) / scale
        for j, cf in enumerate(COEFS):
            out[(cf, reg)] = float(dc[j])
    props = {"mass": f["inertia/weight-lbs"] * LBF / G0, "Ixx": f["inertia/ixx-slugs_ft2"] * SLUG_FT2,
             "Iyy": f["inertia/iyy-slugs_ft2"] * SLUG_FT2, "Izz": f["inertia/izz-slugs_ft2"] * SLUG_FT2, "alpha": alpha0}
    return out, props


def unclaimed(notes: str) -> set[str]:
    """The terms the fit said it did not identify (its notes' warnings)."""
    return set(re.findall(r"(\w+\.\w+) = \S+ \+- \S+: not identified", notes or ""))


def compare(path: str, ref: dict, props: dict) -> list[tuple]:
    """(term, JSBSim, twin scaled to the model's mass and inertia, its 1-sigma, z, claimed) per term."""
    tw = load_aircraft(path)
    scale = {"CL": props["mass"] / tw.mass.mass, "CD": props["mass"] / tw.mass.mass, "CY": props["mass"] / tw.mass.mass,
             "Cl": props["Ixx"] / tw.mass.Ixx, "Cm": props["Iyy"] / tw.mass.Iyy, "Cn": props["Izz"] / tw.mass.Izz}
    not_id = unclaimed(tw.notes)
    rows = []
    for cf in COEFS:
        for reg, v in sorted(tw.aero.get(cf, {}).items()):
            if reg in ("1", "alphadot_hat", "alpha2", "df"):
                continue
            k, s = scale[cf], tw.aero_sigma.get(cf, {}).get(reg, float("nan")) if tw.aero_sigma else float("nan")
            val = v
            if cf == "CD" and reg == "alpha":   # the polar's slope at the trim
                val = v + 2.0 * tw.aero[cf].get("alpha2", 0.0) * props["alpha"]
            j = ref.get((cf, reg), float("nan"))
            z = (val * k - j) / (s * k) if s and s > 0 else float("nan")
            rows.append((f"{cf}.{reg}", j, val * k, s * k, z, f"{cf}.{reg}" not in not_id))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="c172x")
    ap.add_argument("--alt", type=float, default=500.0)
    ap.add_argument("--tas", type=float, default=53.6)
    ap.add_argument("--twin", action="append", default=[], help="an identified aircraft file to compare (repeatable)")
    args = ap.parse_args()
    print(f"machine: {machine()}\n")
    ref, props = jsbsim_derivatives(args.model, args.alt, args.tas)
    print(f"JSBSim {args.model}, trimmed at {args.alt:.0f} m, {args.tas:.1f} m/s (alpha "
          f"{math.degrees(props['alpha']):.2f} deg); mass {props['mass']:.0f} kg\n")
    regs = ("alpha", "beta", "phat", "qhat", "rhat", "de", "da", "dr")
    print("| coefficient | " + " | ".join(regs) + " |\n|---|" + "---|" * len(regs))
    for cf in COEFS:
        cells = [("-" if not np.isfinite(ref[(cf, r)]) else f"{ref[(cf, r)]:+.4g}") for r in regs]
        print(f"| {cf} | " + " | ".join(cells) + " |")
    for path in args.twin:
        rows = compare(path, ref, props)
        claimed = [r for r in rows if r[5] and np.isfinite(r[4]) and np.isfinite(r[1])]
        within = sum(abs(r[4]) <= 2.0 for r in claimed)
        every = [r for r in rows if np.isfinite(r[4]) and np.isfinite(r[1])]
        print(f"\n{path}: {within} of {len(claimed)} claimed terms within 2 sigma of JSBSim's; "
              f"{sum(abs(r[4]) <= 2.0 for r in every)} of {len(every)} terms, claimed or not, within 2 of their sigma\n")
        print("| term | JSBSim | twin (scaled to the model's mass and inertia) | 1-sigma | z | claimed |\n|---|---|---|---|---|---|")
        for name, j, v, s, z, cl in rows:
            print(f"| {name} | {j:+.4g} | {v:+.4g} | {s:.2g} | {z:+.1f} | {'yes' if cl else 'no'} |")


if __name__ == "__main__":
    main()
