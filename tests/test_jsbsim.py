"""JSBSim as a second truth source: its state in the project's truth columns is physically
consistent, its controls come out in the project's sign conventions, the flight-log pipeline and the
estimator run on it, and a twin identified on one JSBSim flight carries another through an air-data
outage."""
import dataclasses

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from airtwin.campaign import cut_air_data  # noqa: E402
from airtwin.cli import main  # noqa: E402
from airtwin.dynamics.aircraft import load_aircraft  # noqa: E402
from airtwin.dynamics.earth import G0  # noqa: E402
from airtwin.dynamics.jsbsim_engine import simulate_jsbsim  # noqa: E402
from airtwin.dynamics.scenario import load_scenario  # noqa: E402
from airtwin.graph.config import EstimatorConfig  # noqa: E402
from airtwin.graph.estimator import Estimator  # noqa: E402
from airtwin.metrics import estimate_metrics  # noqa: E402
from airtwin.sensors.formats.flightlog import read_log, write_flight  # noqa: E402
from airtwin.sensors.suite import load_suite, measure_flight  # noqa: E402


def _scenario(name, duration, **kw):
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, duration=duration, plan=tuple(s for s in sc.plan if s.t <= duration), **kw)
    return sc


@pytest.fixture(scope="module")
def excitation():
    return simulate_jsbsim(_scenario("excitation", 240.0), "c172x")


def test_truth_is_consistent(excitation):
    """TAS is |v - w|, the position integrates the velocity, the specific force balances gravity in
    level flight, and the angular acceleration is the rate's derivative."""
    tr = excitation.truth
    dt = excitation.scenario.dt
    va = np.column_stack([tr["vn"] - tr["wn"], tr["ve"] - tr["we"], tr["vd"] - tr["wd"]])
    assert np.max(np.abs(np.linalg.norm(va, axis=1) - tr["tas"])) < 1e-6
    assert np.max(np.abs(np.diff(tr["pd"]) - 0.5 * (tr["vd"][1:] + tr["vd"][:-1]) * dt)) < 2e-3
    # specific force = dv/dt - g (flat earth: Earth rate and transport rate are below 0.01 m/s^2 here)
    from airtwin.dynamics.rotations import quat_to_dcm_array
    R = quat_to_dcm_array(np.column_stack([tr["qw"], tr["qx"], tr["qy"], tr["qz"]]))
    a_ned = np.column_stack([np.gradient(tr[c], dt) for c in ("vn", "ve", "vd")]) - np.array([0.0, 0.0, G0])
    f_body = np.einsum("nji,nj->ni", R, a_ned)[5:-5]
    f = np.column_stack([tr["fx"], tr["fy"], tr["fz"]])[5:-5]
    assert np.sqrt(np.mean((f_body - f) ** 2)) < 0.05 and np.max(np.abs(f_body - f)) < 0.5
    pdot = np.gradient(tr["p"], dt)
    busy = np.abs(pdot) > 0.05
    assert np.corrcoef(pdot[busy], tr["pdot"][busy])[0, 1] > 0.98


def test_controls_in_the_project_conventions(excitation):
    """The aileron doublet at 60 s starts positive (project: da > 0 rolls left, p < 0); the rudder
    doublet at 120 s starts positive (dr > 0 trailing edge left, yaws left, r < 0)."""
    tr = excitation.truth
    k0, k1 = int(60.2 / 0.01), int(60.8 / 0.01)
    assert np.mean(tr["aileron"][k0:k1]) > np.mean(tr["aileron"][k0 - 300:k0 - 10]) + 0.02
    assert np.mean(tr["p"][k0:k1]) < -0.05
    k0, k1 = int(120.2 / 0.01), int(120.8 / 0.01)
    assert np.mean(tr["rudder"][k0:k1]) > 0.03 and np.mean(tr["r"][k0:k1]) < -0.01


def test_identified_twin_carries_another_flight_through_an_outage(excitation, tmp_path):
    """Train: the excitation flight (still air). Test: survey-20min's first 150 s (turns, 500 m, light
    turbulence, wind 5-7 m/s veering with height, another seed), all air data lost at 60 s. The fast
    variant of benchmarks/jsbsim_twin.py (the target: <= 1.5 m/s and 1 deg over 20 minutes)."""
    train = tmp_path / "train"
    write_flight(train, excitation, measure_flight(excitation, load_suite("realistic"), [], seed=1))
    assert main(["identify", str(train), "-o", str(tmp_path / "c172x.toml"), "--aircraft", "jsbsim-c172x",
                 "--holdout-windows", "1"]) == 0
    twin = load_aircraft(tmp_path / "c172x.toml")
    assert twin.coefficient("CY", "beta") == pytest.approx(-0.39, rel=0.1)  # c172x's CYb is -0.393 (its file)
    sc = _scenario("survey-20min", 150.0, seed=5)
    sc = dataclasses.replace(sc, turbulence=dataclasses.replace(sc.turbulence, intensity="light"))
    fl = simulate_jsbsim(sc, "c172x")
    test = tmp_path / "test"
    write_flight(test, fl, measure_flight(fl, load_suite("realistic"), [], seed=5))
    lg = read_log(test)
    cut_air_data(lg, 60.0)
    m = estimate_metrics(Estimator(lg, twin, EstimatorConfig()).run().columns, fl.truth, t_from=60.0)
    assert m["tas_rmse"] < 1.5 and m["alpha_rmse_deg"] < 1.0 and m["beta_rmse_deg"] < 1.0, m


def test_simulate_command_with_jsbsim(tmp_path, capsys):
    out = tmp_path / "j"
    assert main(["simulate", "--engine", "jsbsim", "--scenario", "paper-200s", "--duration", "20", "-o", str(out),
                 "--no-plots", "-q"]) == 0
    assert 'engine = "jsbsim c172p"' in (out / "meta.toml").read_text()
    assert main(["simulate", "--engine", "jsbsim", "--aircraft", "no-such-plane", "--scenario", "paper-200s",
                 "--duration", "5", "-o", str(out), "-q"]) == 2
    assert "cannot load" in capsys.readouterr().err
    assert main(["simulate", "--aircraft", "c172x", "--scenario", "paper-200s", "-o", str(out), "-q"]) == 2


def test_c172p_flown_by_the_projects_autopilot():
    """c172p has no autopilot of its own: the project's flies it through survey-20min's first turn and
    climb (to heading 90 deg at 60 s, 650 m from 180 s)."""
    fl = simulate_jsbsim(_scenario("survey-20min", 300.0), "c172p")
    tr = fl.truth
    k0, k1 = int(140.0 / 0.01), int(175.0 / 0.01)  # moderate turbulence: the mean over 35 s
    # the heading loop is proportional (bank = k_psi x heading error): the few degrees of steady bank the
    # C172 flies in this crosswind leave as many degrees of heading error
    assert abs(np.degrees(np.mean(tr["yaw"][k0:k1])) - 90.0) < 5.0
    assert tr["alt"][-1] > 600.0 and np.max(np.abs(np.degrees(tr["roll"]))) < 30.0
    assert fl.aircraft.name == "jsbsim-c172p" and fl.info["engine"] == "jsbsim c172p"


@pytest.mark.parametrize("model", ["c172p", "DHC6"])
def test_the_start_is_trimmed_in_the_wind_at_the_scenarios_airspeed(model):
    """survey-20min (turbulence off) starts in a 5 m/s wind across the heading: the first second flies at the scenario's
    TAS with no sideslip (JSBSim's initial condition, given TAS and wind, keeps the ground speed instead,
    which started a tailwind 10 m/s slow and a crosswind in a 5 deg sideslip). The DHC-6 Twin Otter, the
    second class of aircraft, trims there too."""
    sc = _scenario("survey-20min", 2.0)
    sc = dataclasses.replace(sc, turbulence=dataclasses.replace(sc.turbulence, intensity="none"))
    fl = simulate_jsbsim(sc, model)
    tr = fl.truth
    wind = np.hypot(tr["wn"][0], tr["we"][0])
    assert wind > 3.0  # the test needs the wind
    assert tr["tas"][:100] == pytest.approx(sc.initial.tas, abs=0.5)  # the DHC-6 sheds 0.3 m/s: its turbines spool
    assert np.max(np.abs(np.degrees(tr["beta"][:100]))) < 0.5


def test_propeller_speeds_are_recorded_and_explain_the_thrust(excitation, tmp_path):
    """The engine records each propeller's speed [rad/s] (c172x: 2000-2700 rpm in cruise); with it, JSBSim's
    thrust is the fixed-pitch propeller's T = rho n^2 D^4 C_T(J), C_T quadratic in J to 2 % of the thrust,
    where a thrust linear in the throttle over V leaves 10 %: what the propeller thrust model stands on.
    The sensor suite turns the speeds into the log's engine stream."""
    tr = excitation.truth
    w = tr["prop_speed_1"]
    assert 2000 * np.pi / 30 < np.median(w) < 2700 * np.pi / 30
    n, D, V, rho = w / (2 * np.pi), 75 * 0.0254, tr["tas"], tr["rho"]
    A = np.column_stack([rho * n ** 2 * D ** 4, rho * n * V * D ** 3, rho * V ** 2 * D ** 2])
    c, *_ = np.linalg.lstsq(A, tr["thrust"], rcond=None)
    assert np.sqrt(np.mean((A @ c - tr["thrust"]) ** 2)) < 0.02 * np.mean(tr["thrust"])
    J = V / (n * D)
    assert c[0] > 0 and np.all(np.diff(np.polyval(c[::-1], np.linspace(J.min(), J.max(), 20))) < 0)  # C_T falls with J
    B = (tr["throttle"] / V)[:, None]
    k, *_ = np.linalg.lstsq(B, tr["thrust"], rcond=None)
    assert np.sqrt(np.mean((B @ k - tr["thrust"]) ** 2)) > 0.05 * np.mean(tr["thrust"])
    data = measure_flight(excitation, load_suite("realistic"), [], seed=1)
    e = data.streams["engine"]
    assert list(e) == ["t", "prop_speed"] and np.std(e["prop_speed"] - np.interp(e["t"], tr["t"], w)) < 1.5
