"""airtwin: trustworthy air data from IMU, GPS, magnetometer, barometer and a digital twin of the aircraft.

One import name holds the layers, lowest first: airtwin.dynamics (truth), airtwin.sensors (instruments,
faults; file formats in airtwin.sensors.formats), airtwin.factors (GTSAM factors), airtwin.graph (the
estimator and the fault monitor), then this package's own modules (command line, campaigns, reports,
identification, baselines). docs/architecture.md describes them.
"""
import os as _os

__version__ = "0.1.0"

# In the repository the layers' folders sit beside this one (dynamics/, sensors/, factors/, graph/);
# installed, they are below it (pyproject.toml's package-dir). Python started in the repository finds
# this folder first, before any installed copy, so the layers are looked up beside it too.
_root = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
if _os.path.isfile(_os.path.join(_root, "pyproject.toml")) and \
        _os.path.isfile(_os.path.join(_root, "graph", "keyframes.py")):
    __path__.append(_root)
