"""Linear modes of navion-nelson at Nelson's reference condition against the published roots.

    python benchmarks/modes.py

Bounds: wn within 5 %, zeta within 10 % (short period, phugoid, Dutch roll), roll
time constant within 5 %, spiral stable with tau within a factor 2. Columns: the linearisation under
Nelson's simplifications (thrust independent of speed, Zq = 0) and the full 6-DOF model.
"""
from _machine import machine

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.trim import TrimCondition, linearize, modes, trim

PUBLISHED = {"short period": (3.60, 0.69), "phugoid": (0.214, 0.080), "dutch roll": (2.39, 0.20),
             "roll": (None, 0.119), "spiral": (None, 114.0)}


def main():
    ac = load_aircraft("navion-nelson")
    tr = trim(ac, TrimCondition(53.64, 0.0))
    res = {a: {m.name: m for m in modes(linearize(ac, tr, assumptions=a), 53.64)} for a in ("nelson", "full")}
    print(f"machine: {machine()}")
    print("navion-nelson, sea level, 53.64 m/s; published: Nelson Examples 4.3 / 5.3\n")
    print("| mode | quantity | published | Nelson assumptions | error | full 6-DOF | error | bound | within bound (nelson / full) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, (wn, second) in PUBLISHED.items():
        rows = [("wn [rad/s]", wn, "wn", 0.05), ("zeta", second, "zeta", 0.10)] if wn else \
            [("tau [s]", second, "tau", 0.05 if name == "roll" else 1.0)]
        for label, pub, attr, tol in rows:
            vals = [getattr(res[a][name], attr) for a in ("nelson", "full")]
            errs = [(v - pub) / pub * 100 for v in vals]
            if name == "spiral":
                ok = ["yes" if res[a][name].eigenvalue.real < 0 and pub / 2 < v < pub * 2 else "NO"
                      for a, v in zip(("nelson", "full"), vals)]
                bound = "stable, x2"
            else:
                ok = ["yes" if abs(e) <= tol * 100 else "NO" for e in errs]
                bound = f"{tol * 100:.0f} %"
            print(f"| {name} | {label} | {pub:g} | {vals[0]:.4g} | {errs[0]:+.1f} % | {vals[1]:.4g} | "
                  f"{errs[1]:+.1f} % | {bound} | {ok[0]} / {ok[1]} |")
    dxu = linearize(ac, tr, assumptions="full")[0, 0] - linearize(ac, tr, assumptions="nelson")[0, 0]
    print(f"\nfull - Nelson X_u = {dxu:.4f} 1/s; -T/(m V) = {-tr.thrust / (ac.mass.mass * 53.64):.4f} 1/s "
          "(thrust = eta P / V falls with speed; Nelson holds it constant): this raises the phugoid damping.")


if __name__ == "__main__":
    main()
