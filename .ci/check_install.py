"""The installed distribution holds one top-level import name, airtwin: its files (or, installed in
editable mode, its import hook's map) name no other; `import graph`, `sensors`, `factors` and `dynamics`
fail; the layers import below airtwin; `airtwin --version` runs. Run it outside the repository."""
import importlib
import importlib.metadata as md
import importlib.util
import os
import shutil
import subprocess
import sys

OLD = ("graph", "sensors", "factors", "dynamics")
dist = md.distribution("airtwin")
tops, hooks = set(), []
for f in dist.files or ():
    head = f.parts[0]
    if head in ("..", "__pycache__") or head.endswith((".dist-info", ".egg-info")):
        continue                                   # the console script, the metadata
    if head.startswith("__editable__") and head.endswith("_finder.py"):
        hooks.append(head[:-3])
    elif not head.startswith("__editable__"):
        tops.add(head[:-3] if head.endswith(".py") else head)
for hook in hooks:                                # editable: the names the import hook maps
    mapping = importlib.import_module(hook).MAPPING
    tops |= {name.split(".")[0] for name in mapping}
if tops != {"airtwin"}:
    sys.exit(f"the distribution installs the top-level names {sorted(tops)}, not just airtwin")
for old in OLD:
    if importlib.util.find_spec(old) is not None:
        sys.exit(f"import {old} works ({importlib.util.find_spec(old).origin}): it must not")
for layer in ("airtwin.dynamics", "airtwin.sensors", "airtwin.sensors.formats", "airtwin.factors", "airtwin.graph",
              "airtwin.baselines"):
    importlib.import_module(layer)
exe = shutil.which("airtwin") or os.path.join(os.path.dirname(sys.executable), "airtwin")
out = subprocess.run([exe, "--version"], capture_output=True, text=True)
if out.returncode != 0 or not out.stdout.startswith("airtwin "):
    sys.exit(f"airtwin --version failed: {out.stdout}{out.stderr}")
print(f"{'editable' if hooks else 'plain'} install: one import name (airtwin), old names absent, {out.stdout.strip()}")
