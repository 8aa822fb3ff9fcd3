"""The package's shape: one import name (airtwin), layers that import downwards only, no import cycle at
import time, no library module that imports the command line, and the EKF baseline without GTSAM."""
import ast
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: import name -> folder, as pyproject.toml's package-dir installs them
FOLDERS = {"airtwin": ROOT / "airtwin", "airtwin.dynamics": ROOT / "dynamics", "airtwin.sensors": ROOT / "sensors",
           "airtwin.factors": ROOT / "factors", "airtwin.graph": ROOT / "graph"}
OLD_NAMES = ("dynamics", "sensors", "factors", "graph")
#: the layers, lowest first; a module may import its own layer and those below
LAYERS = ("airtwin.errors", "airtwin.dynamics", "airtwin.sensors", "airtwin.factors", "airtwin.graph", "airtwin")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            if name.split(".")[1:2] and name.split(".")[1] in OLD_NAMES and pkg == "airtwin":
                continue  # not a folder of the airtwin package itself
            mods[name] = path
    return mods


MODULES = _modules()


def _imports(name: str, path: Path, module_level_only: bool) -> set[str]:
    """The airtwin modules `name` imports (module level only: what runs at import time)."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    out = set()

    def visit(node, top):
        for child in ast.iter_child_nodes(node):
            inner = top and not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import) and (top or not module_level_only):
                out.update(a.name for a in child.names)
            elif isinstance(child, ast.ImportFrom) and (top or not module_level_only):
                base = child.module or ""
                if child.level:
                    pkg = name if is_pkg else name.rsplit(".", 1)[0]
                    pkg = ".".join(pkg.split(".")[:len(pkg.split(".")) - child.level + 1])
                    base = f"{pkg}.{base}" if base else pkg
                out.add(base)
                out.update(f"{base}.{a.name}" for a in child.names)   # `from pkg import module`
            visit(child, inner)
    visit(tree, True)
    return {m for m in out if m in MODULES}


def _layer(module: str) -> int:
    if module == "airtwin.errors" or module == "airtwin":
        return 0
    return max(i for i, prefix in enumerate(LAYERS) if module == prefix or module.startswith(prefix + "."))


def test_every_source_uses_the_one_import_name():
    """No import of the old top-level names anywhere in the project (package, tests, benchmarks)."""
    bad = []
    for path in [*ROOT.glob("*/**/*.py")]:
        if ".git" in path.parts or "build" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            bad += [f"{path.relative_to(ROOT)}:{node.lineno}: {n}" for n in names if n.split(".")[0] in OLD_NAMES]
    assert not bad, "\n".join(bad)


def test_the_old_top_level_names_are_not_importable(tmp_path):
    """Installed (run outside the repository), only airtwin is importable; its layers are below it."""
    code = textwrap.dedent("""
        import importlib, importlib.util
        for old in ("graph", "sensors", "factors", "dynamics"):
            try:
                importlib.import_module(old)
            except ModuleNotFoundError:
                continue
            raise SystemExit(f"import {old} works: " + str(importlib.util.find_spec(old).origin))
        import airtwin.dynamics, airtwin.sensors.formats, airtwin.factors, airtwin.graph, airtwin.baselines
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stdout + out.stderr


@pytest.mark.parametrize("module", sorted(MODULES))
def test_layers_import_downwards(module):
    """A module imports (anywhere in it) its own layer and the ones below: dynamics -> sensors -> factors
    -> graph -> the application package; airtwin.errors is below them all."""
    up = [m for m in _imports(module, MODULES[module], module_level_only=False) if _layer(m) > _layer(module)]
    assert not up, f"{module} imports higher layers: {up}"


def test_no_library_module_imports_the_command_line():
    users = [m for m in MODULES if m != "airtwin.cli" and "airtwin.cli" in _imports(m, MODULES[m], False)]
    assert not users


@pytest.mark.parametrize("module_level_only", [True, False], ids=["at import time", "inside functions too"])
def test_no_import_cycle(module_level_only):
    """The modules' imports form no cycle (Tarjan's strongly connected components): at import time, and
    counting the imports inside functions too (a lazy import must not hide a cycle)."""
    graph = {m: _imports(m, p, module_level_only) for m, p in MODULES.items()}
    index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    assert not cycles, cycles


def test_the_configuration_and_the_paper_ekf_need_no_gtsam(tmp_path):
    """The settings, the outputs and the paper's EKF import and run with GTSAM blocked."""
    code = textwrap.dedent("""
        import dataclasses, sys
        sys.modules["gtsam"] = None          # any import of gtsam now raises ImportError
        from airtwin.baselines.ekf import NavEkf
        from airtwin.dynamics.scenario import load_scenario
        from airtwin.dynamics.simulate import simulate
        from airtwin.graph.config import EstimatorConfig, MonitorConfig
        from airtwin.sensors.formats.flightlog import read_log, write_flight
        from airtwin.sensors.suite import load_suite, measure_flight
        EstimatorConfig(), MonitorConfig()
        sc = load_scenario("paper-200s")
        sc = dataclasses.replace(sc, duration=15.0, plan=tuple(s for s in sc.plan if s.t <= 15.0))
        fl = simulate(sc)
        log = read_log(write_flight(sys.argv[1], fl, measure_flight(fl, load_suite("realistic"), [], seed=1)))
        c = NavEkf(log).run().columns
        print(len(c["t"]), "gtsam" in sys.modules and sys.modules["gtsam"] is not None)
    """)
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "log")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    n, loaded = out.stdout.split()
    assert int(n) > 140 and loaded == "False"


def _modules_in(folder: Path) -> set[str]:
    return {p.stem for p in folder.glob("*.py") if p.stem != "__init__"}


def test_the_readme_layout_table_and_the_architecture_doc_match_the_tree():
    """The README's layout table lists each package folder's modules, exactly; docs/architecture.md names
    every module."""
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Layout"):readme.index("## Documentation")]
    rows = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`") and "/" in cells[0]:
            folder = cells[0].split("`")[1]
            rows[folder] = {m[:-3] for m in re.findall(r"`([a-z_]+\.py)`", cells[2])}
    folders = {"dynamics/", "sensors/", "sensors/formats/", "factors/", "graph/", "airtwin/", "airtwin/baselines/"}
    assert set(rows) == folders
    for folder, listed in rows.items():
        assert listed == _modules_in(ROOT / folder), folder
    arch = (ROOT / "docs" / "architecture.md").read_text()
    named = set(re.findall(r"`([a-z_]+)`", arch))
    missing = sorted(f"{folder}{m}.py" for folder in folders for m in _modules_in(ROOT / folder) - named)
    assert not missing, f"docs/architecture.md does not name {missing}"
