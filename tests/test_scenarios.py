"""Built-in scenarios and the autopilot that flies them (acceptance 3), determinism, file errors (5)."""
import dataclasses
import math

import numpy as np
import pytest

from airtwin.dynamics.config import ConfigError
from airtwin.dynamics.scenario import Segment, available_scenarios, load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.metrics import autopilot_tracking


@pytest.mark.parametrize("name", ["paper-200s", "racetrack", "climb-descent", "cruise-1h", "excitation",
                                  "survey-20min"])
def test_builtin_scenarios_load(name):
    assert name in available_scenarios()
    sc = load_scenario(name)
    assert sc.duration > 0 and sc.name == name


def test_paper_flight_tracking_in_still_air(paper_flight):
    """Acceptance 3: altitude within 5 m and heading within 2 deg in level flight; the 45 deg turn and
    the climb are captured with less than 10 % overshoot."""
    m = autopilot_tracking(paper_flight)
    assert m["level_alt_error_max"] < 5.0
    assert m["heading_error_max"] < 2.0
    assert len(m["turns"]) == 1 and m["turns"][0]["change_deg"] == pytest.approx(45.0)
    assert m["turn_overshoot_pct_max"] < 10.0
    assert len(m["climbs"]) == 1 and m["climbs"][0]["change_m"] == pytest.approx(90.0)
    assert m["climb_overshoot_pct_max"] < 10.0
    tr = paper_flight.truth
    k20, k120, k180 = (int(t / 0.01) for t in (20, 120, 180))
    assert abs(math.degrees(tr["yaw"][k120]) - 45.0) < 0.5      # turned east by 45 deg
    assert tr["alt"][-1] == pytest.approx(590.0, abs=2.0)        # climbed and levelled off
    assert -tr["vd"][(k120 + k180) // 2] == pytest.approx(1.5, abs=0.2)  # at the commanded rate


def _controlled(flight):
    tr = flight.truth
    assert np.max(np.abs(tr["roll"])) < math.radians(45)
    assert np.max(tr["alpha"]) < math.radians(12)       # below the stall of a light aircraft
    assert np.min(tr["tas"]) > 30.0
    assert np.max(np.abs(tr["alt"] - flight.commands["alt_target"])) < 150.0


def test_moderate_turbulence_stays_controlled_fast_variant():
    sc = load_scenario("cruise-1h")
    flight = simulate(sc, duration=300.0)
    _controlled(flight)
    assert np.std(flight.truth["wd"]) > 1.0  # the turbulence is really there


@pytest.mark.slow
def test_moderate_turbulence_one_hour_cruise_stays_controlled():
    """Acceptance 3, second half: 1 h in moderate turbulence and sheared wind, still controlled."""
    flight = simulate(load_scenario("cruise-1h"))
    _controlled(flight)
    assert flight.truth["t"][-1] == pytest.approx(3600.0)


def test_same_seed_same_flight_other_seed_other_flight():
    sc = dataclasses.replace(load_scenario("cruise-1h"), duration=20.0, plan=())
    a, b = simulate(sc), simulate(sc)
    c = simulate(dataclasses.replace(sc, seed=sc.seed + 1))
    for k in a.truth:
        assert np.array_equal(a.truth[k], b.truth[k]), k
    assert not np.allclose(a.truth["wd"], c.truth["wd"])


def test_excitation_shapes():
    d = Segment(t=10.0, excitation="doublet", amplitude=0.1, pulse=1.0)
    assert [d.excitation_value(t) for t in (9.9, 10.5, 11.5, 12.1)] == [None, 0.1, -0.1, None]
    s = Segment(t=0.0, excitation="3211", amplitude=0.1, pulse=0.5)
    vals = [s.excitation_value(t) for t in (0.2, 1.4, 1.6, 2.4, 2.6, 3.2, 3.6)]
    assert vals == [0.1, 0.1, -0.1, -0.1, 0.1, -0.1, None]


def test_negative_excitation_amplitude_flips_the_input():
    d = Segment(t=0.0, excitation="doublet", amplitude=-0.1, pulse=1.0)
    assert [d.excitation_value(t) for t in (0.5, 1.5)] == [-0.1, 0.1]


def test_relative_aircraft_file_is_beside_the_scenario(tmp_path):
    import shutil

    from airtwin.dynamics.aircraft import DATA_DIR
    shutil.copy(DATA_DIR / "navion-seckel.toml", tmp_path / "my-plane.toml")
    (tmp_path / "s.toml").write_text('name = "s"\naircraft = "my-plane.toml"\n')
    sc = load_scenario(tmp_path / "s.toml")
    from airtwin.dynamics.aircraft import load_aircraft
    assert load_aircraft(sc.aircraft).name == "navion-seckel"


def test_excitation_moves_the_surface_open_loop():
    sc = load_scenario("excitation")
    fl = simulate(sc, duration=20.0)
    tr = fl.truth
    t = tr["t"]
    de = tr["elevator"]
    base = de[(t > 8) & (t < 10)].mean()
    up = de[(t > 10.6) & (t < 11.0)].mean() - base
    down = de[(t > 11.6) & (t < 12.0)].mean() - base
    assert up == pytest.approx(math.radians(2.0), rel=0.1)
    assert down == pytest.approx(-math.radians(2.0), rel=0.15)


def test_untrimmable_start_names_the_file_and_field(tmp_path):
    p = tmp_path / "fast.toml"
    p.write_text('name = "fast"\n[initial]\ntas = 95.0\nalt = 3000.0\n')
    with pytest.raises(ConfigError) as e:
        simulate(load_scenario(p))
    msg = str(e.value)
    assert "fast.toml" in msg and "initial" in msg and "throttle" in msg


@pytest.mark.parametrize("body, field", [
    ('[[plan]]\nt = 5.0\nexcitation = "sine"\n', "plan"),
    ('[[plan]]\nt = 500.0\n', "plan[0].t"),
    ('[wind]\nshear = "table"\ntable_alt = [0.0]\ntable_speed = [1.0]\ntable_from_dir = [0.0]\n', "wind"),
    ('[initial]\nlat_deg = 95.0\n', "initial"),
    ('seed = 1.5\n', "seed"),
    ('[[gusts]]\nt_start = 1.0\nduration = 0.0\namplitude = [0.0, 1.0, 0.0]\n', "gusts[0]"),
])
def test_bad_scenario_values(tmp_path, body, field):
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n' + body)
    with pytest.raises(ConfigError) as e:
        sc = load_scenario(p)
        sc.wind_field()
    assert "s.toml" in str(e.value) and field in str(e.value)
