"""Routine flights (dynamics.routine): a seeded random plan without excitation inputs, inside its limits, flown
by the simulator; a seeded random mean wind with shear."""
import dataclasses
import itertools
import math

import numpy as np
import pytest

from airtwin.dynamics.config import ConfigError, build
from airtwin.dynamics.rotations import wrap_pi
from airtwin.dynamics.routine import RandomWindConfig, RoutineConfig, random_wind, routine_plan
from airtwin.dynamics.scenario import Initial, load_scenario
from airtwin.dynamics.simulate import simulate

START = Initial(alt=500.0, tas=53.64, heading=math.radians(30.0))


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5, 6, 7, 8])
def test_a_routine_plan_is_a_pure_function_of_its_seed_within_its_limits(seed):
    cfg = RoutineConfig()
    plan = routine_plan(seed, 1200.0, START)
    assert plan == routine_plan(seed, 1200.0, START)          # the same seed, the same plan
    assert plan != routine_plan(seed + 100, 1200.0, START)
    # routine flying only: no doublets, 3-2-1-1s or bank holds
    assert all(s.excitation == "none" and s.bank is None for s in plan)
    t = np.array([0.0] + [s.t for s in plan])
    assert np.all(np.diff(t) >= cfg.leg_min - 1e-3) and np.all(np.diff(t) <= cfg.leg_max + 1e-3)
    assert 1200.0 - t[-1] <= cfg.leg_max
    headings = [START.heading] + [s.heading for s in plan]
    turns = np.degrees(np.abs([wrap_pi(b - a) for a, b in itertools.pairwise(headings)]))
    assert np.all(turns >= 30.0 - 1e-6) and np.all(turns <= 180.0 + 1e-6)
    alt, t_level = START.alt, 0.0
    for s in plan:
        if s.alt is not None:  # a climb or descent of 50-200 m at 1-3 m/s, once the last one is done
            assert s.t >= t_level - 1e-6
            assert 50.0 - 1e-6 <= abs(s.alt - alt) <= 200.0 + 1e-6 and 1.0 <= s.climb_rate <= 3.0
            assert START.alt - cfg.band <= s.alt <= START.alt + cfg.band
            t_level = s.t + abs(s.alt - alt) / s.climb_rate
            alt = s.alt
        if s.tas is not None:
            assert abs(s.tas / START.tas - 1.0) <= 0.10 + 1e-9


def test_over_many_seeds_the_plans_turn_both_ways_climb_descend_and_change_speed():
    plans = [routine_plan(seed, 600.0, START) for seed in range(40)]
    segs = [s for p in plans for s in p]
    headings = [(p[i - 1].heading if i else START.heading, s.heading) for p in plans for i, s in enumerate(p)]
    turns = [wrap_pi(b - a) for a, b in headings]
    assert min(turns) < -math.radians(90) and max(turns) > math.radians(90)
    assert any(s.alt is not None and s.alt > START.alt for s in segs)
    assert any(s.alt is not None and s.alt < START.alt for s in segs)
    speeds = [s.tas for s in segs if s.tas is not None]
    assert min(speeds) < START.tas < max(speeds)


def test_the_simulator_flies_a_routine_plan():
    """The Navion on a routine plan in the scenario's turbulence: at the end of each leg long enough for it,
    the heading within 10 deg of the leg's and the altitude within 15 m of the last target."""
    sc = load_scenario("survey-20min")
    sc = dataclasses.replace(sc, duration=300.0, seed=3, plan=routine_plan(3, 300.0, sc.initial))
    tr = simulate(sc).truth
    heading, alt, t_alt, climb_time = sc.initial.heading, sc.initial.alt, 0.0, 0.0
    checked = 0
    for i, s in enumerate(sc.plan):
        t_end = sc.plan[i + 1].t if i + 1 < len(sc.plan) else sc.duration
        k = np.searchsorted(tr["t"], t_end - 1.0)
        if s.alt is not None:
            t_alt, climb_time, alt = s.t, abs(s.alt - alt) / s.climb_rate + 30.0, s.alt
        if t_end - s.t > 20.0 + math.degrees(abs(wrap_pi(s.heading - heading))) / 3.0:  # 3 deg/s and settled
            assert abs(math.degrees(wrap_pi(tr["yaw"][k] - s.heading))) < 10.0, (s, t_end)
            checked += 1
        if t_end - t_alt > climb_time:
            assert abs(tr["alt"][k] - alt) < 15.0, (s, t_end)
        heading = s.heading
    assert checked >= 2


@pytest.mark.parametrize("seed", range(12))
def test_a_random_wind_is_seeded_in_its_range_and_shears(seed):
    h = 500.0
    w = random_wind(seed, h)
    assert w == random_wind(seed, h) and w != random_wind(seed + 1, h)
    mean = w.mean_wind()
    wn, we, wd = mean.ned(h)
    assert 5.0 <= math.hypot(wn, we) <= 15.0 + 1e-9 and wd == 0.0
    # the wind changes with height: weaker near the ground, and a table turns with it
    low = math.hypot(*mean.ned(50.0)[:2])
    assert low < 0.9 * math.hypot(wn, we)
    if w.shear == "table":
        d_low, d_h = (math.atan2(*mean.ned(z)[1::-1]) for z in (0.0, h))
        assert math.radians(10.0) - 1e-6 <= abs(wrap_pi(d_h - d_low)) <= math.radians(45.0) + 1e-6
    else:
        assert w.shear == "power"


def test_both_shear_models_are_drawn():
    assert {random_wind(s, 500.0).shear for s in range(20)} == {"power", "table"}


def test_bad_routine_limits_name_the_field():
    with pytest.raises(ConfigError, match="leg_min"):
        build(RoutineConfig, {"leg_min": 200.0}, "routine")
    with pytest.raises(ConfigError, match="band"):
        build(RoutineConfig, {"band": 100.0}, "routine")
    with pytest.raises(ConfigError, match="speed_min"):
        build(RandomWindConfig, {"speed_min": 20.0}, "wind")
