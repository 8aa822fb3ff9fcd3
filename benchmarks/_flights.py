"""The benchmarks' standard flight: survey-20min (turns, climbs and descents, moderate turbulence, an
8 m/s wind veering with height), realistic sensors, and the estimator's twin: navion-nelson with every
aerodynamic coefficient off by a seeded random 10-20 % and the mass by 3 % (Aircraft.perturbed)."""
import dataclasses

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.sensors.suite import load_suite, measure_flight


def survey(duration: float, twin_seed: int = 7, faults=()):
    """(scenario, flight, measured data, twin) of survey-20min cut to duration [s]."""
    sc = load_scenario("survey-20min")
    sc = dataclasses.replace(sc, duration=duration, plan=tuple(s for s in sc.plan if s.t <= duration))
    flight = simulate(sc)
    data = measure_flight(flight, load_suite("realistic"), list(faults), seed=sc.seed)
    return sc, flight, data, flight.aircraft.perturbed(twin_seed)


def describe(sc, twin_seed: int) -> str:
    return (f"flight: {sc.name}, {sc.duration:.0f} s, turbulence {sc.turbulence.intensity}, wind table "
            f"{sc.wind.table_speed} m/s; twin: coefficients 10-20 % off (seed {twin_seed}), mass 3 % off")
