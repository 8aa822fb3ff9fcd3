import dataclasses

import pytest

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate


@pytest.fixture(scope="session")
def navion():
    return load_aircraft("navion-nelson")


@pytest.fixture(scope="session")
def paper_flight():
    """The paper's 200 s flight in still air (about 1 s to simulate)."""
    return simulate(load_scenario("paper-200s"))


@pytest.fixture(scope="session")
def windy_flight():
    """60 s of the paper's flight with moderate turbulence, a gust and a tabulated wind shear."""
    from airtwin.dynamics.scenario import GustConfig, TurbulenceConfig, WindConfig

    sc = load_scenario("paper-200s")
    sc = dataclasses.replace(
        sc, duration=60.0, seed=7, plan=tuple(s for s in sc.plan if s.t <= 60.0),
        wind=WindConfig(speed=8.0, from_dir=4.0, shear="table", table_alt=(0.0, 400.0, 600.0),
                        table_speed=(4.0, 8.0, 11.0), table_from_dir=(3.8, 4.0, 4.3)),
        turbulence=TurbulenceConfig("moderate"),
        gusts=(GustConfig(40.0, 4.0, (0.0, 3.0, -2.0)),))
    return simulate(sc)


@pytest.fixture(scope="session")
def paper_20s_log(tmp_path_factory):
    """The paper's flight, first 20 s, truth only, as a flight-log folder: (folder, flight)."""
    from airtwin.sensors.formats.flightlog import write_flight

    sc = load_scenario("paper-200s")
    sc = dataclasses.replace(sc, duration=20.0, plan=tuple(s for s in sc.plan if s.t <= 20.0))
    folder = tmp_path_factory.mktemp("paper20") / "sim"
    flight = simulate(sc)
    write_flight(folder, flight)
    return folder, flight
