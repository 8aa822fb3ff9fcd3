"""Do two versions of airtwin give the same files? For a change that must not change any number.

    python benchmarks/same_outputs.py run OUT [--airtwin PATH]   the reference commands' outputs into OUT
    python benchmarks/same_outputs.py compare A B                  byte by byte; a table of what differs

The commands: `airtwin demo`; a paper-200s flight (seed 3, realistic sensors, a 3 m/s Pitot bias from
100 s) estimated online and in batch mode; a campaign of 4 runs (the detection campaign) and its report;
the conversion of both sample logs in tests/data and an estimate of the PX4 one; an 80 s JSBSim c172p
flight, its estimate and an identification from it; `airtwin trim --json`; `airtwin list`. Run it with
each version installed (or --airtwin pointing at each version's command), then compare.

Files must be byte-identical, except: JSON keys that hold times (wall, seconds, latency, real_time, _ms),
text lines that report speed ("x real time", "in N s"), and the checkout's own path (meta.toml's
scenario_file names the shipped scenario by its absolute path): the same fields differ between two runs of
one version.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VOLATILE_KEY = re.compile(r"(wall|seconds|latency|real_time|_ms$|elapsed)")
VOLATILE_LINE = re.compile(r"(real time|\bin [0-9.]+ s\b|runs in|[0-9.]+it/s|elapsed)")


def _jobs(data: Path) -> list[list[tuple[str, list[str]]]]:
    """Groups of (output name, airtwin arguments); a group runs in order, groups side by side."""
    ulg, bin_ = str(data / "sample_log_small.ulg"), str(data / "center_0003.bin")
    return [
        [("demo", ["demo", "-o", "demo", "-q"])],
        [("sim", ["simulate", "--scenario", "paper-200s", "--seed", "3", "--sensors", "realistic", "--fault",
                  "pitot:bias@100:magnitude=3", "-o", "sim", "-q"]),
         ("batch", ["estimate", "sim", "--mode", "batch", "-o", "batch", "-q"]),
         ("online", ["estimate", "sim", "--mode", "online", "--no-plots", "-o", "online", "-q"]),
         ("trim", ["trim", "--json"]), ("list", ["list"])],
        [("camp", ["campaign", str(data / "detection.toml"), "-o", "camp", "--limit", "4", "--jobs", "2", "-q"]),
         ("report", ["report", "camp"])],
        [("conv_px4", ["convert", ulg, "-o", "conv_px4"]), ("conv_ap", ["convert", bin_, "-o", "conv_ap"]),
         ("est_px4", ["estimate", ulg, "--aircraft", "navion-nelson", "--no-twin", "-o", "est_px4", "-q"])],
        [("jsb", ["simulate", "--engine", "jsbsim", "--aircraft", "c172p", "--scenario", "paper-200s", "--duration",
                  "80", "--sensors", "realistic", "-o", "jsb", "-q"]),
         ("jsb_est", ["estimate", "jsb", "--aircraft", "jsbsim-c172p-power", "--no-plots", "-o", "jsb_est", "-q"]),
         ("ident", ["identify", "jsb", "-o", "ident/twin.toml", "--aircraft", "jsbsim-c172p-power"])],
    ]


def run(out: Path, airtwin: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    data = out / "inputs"   # the inputs at a fixed place: meta.toml records a converted log's path
    data.mkdir(exist_ok=True)
    for src in (ROOT / "tests/data/px4-ulog/sample_log_small.ulg", ROOT / "tests/data/ardupilot-dataflash/center_0003.bin",
                ROOT / "campaigns/detection.toml"):
        shutil.copy(src, data / src.name)

    def group(jobs):
        for name, args in jobs:
            with open(out / f"{name}.txt", "w") as log:
                rc = subprocess.run([airtwin, *args], cwd=out, stdout=log, stderr=subprocess.STDOUT).returncode
            print(f"{name}: exit {rc}", flush=True)

    groups = _jobs(Path("inputs"))
    with ThreadPoolExecutor(2) as pool:   # the campaign uses both cores alone
        list(pool.map(group, [g for g in groups if g[0][0] != "camp"]))
    group(next(g for g in groups if g[0][0] == "camp"))


def _clean(obj):
    if isinstance(obj, dict):
        return {k: (None if VOLATILE_KEY.search(k) else _clean(v)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def _same(p: Path, x: bytes, y: bytes, roots: tuple[bytes, bytes]) -> bool:
    if x == y:
        return True
    x, y = x.replace(roots[0], b"<checkout>"), y.replace(roots[1], b"<checkout>")
    if x == y:
        return True
    if p.suffix == ".json":
        return _clean(json.loads(x)) == _clean(json.loads(y))
    if p.suffix in (".txt", ".md", ".html", ".toml", ".csv"):
        keep = lambda b: [ln for ln in b.decode(errors="replace").splitlines() if not VOLATILE_LINE.search(ln)]  # noqa: E731
        return keep(x) == keep(y)
    return False


def _checkout(folder: Path) -> bytes:
    """The checkout a run's meta.toml names (scenario_file), as bytes, or b"\\0" when none."""
    for meta in folder.glob("*/meta.toml"):
        m = re.search(rb'scenario_file = "(.*)/dynamics/data/scenarios/', meta.read_bytes())
        if m:
            return m.group(1)
    return b"\0"


def compare(a: Path, b: Path) -> int:
    fa = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    fb = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    roots = (_checkout(a), _checkout(b))
    only = sorted(fa ^ fb)
    same_bytes = sum((a / p).read_bytes() == (b / p).read_bytes() for p in fa & fb)
    differ = [p for p in sorted(fa & fb) if not _same(p, (a / p).read_bytes(), (b / p).read_bytes(), roots)]
    print("| files compared | byte-identical | same but for times and the checkout's path | differing | in one only |")
    print(f"|---|---|---|---|---|\n| {len(fa & fb)} | {same_bytes} | {len(fa & fb) - same_bytes - len(differ)} | "
          f"{len(differ)} | {len(only)} |")
    for p in differ:
        print(f"differs: {p}")
    for p in only:
        print(f"in one only: {p}")
    return 1 if differ or only else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("out", type=Path)
    r.add_argument("--airtwin", default=shutil.which("airtwin") or "airtwin", help="the airtwin command to run")
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = ap.parse_args()
    if args.what == "run":
        run(args.out.resolve(), args.airtwin)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
