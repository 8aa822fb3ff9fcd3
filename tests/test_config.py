"""Configuration files: every problem is reported with the file and the dotted field."""
import math

import pytest

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.config import ConfigError
from airtwin.dynamics.scenario import load_scenario


def write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_unknown_key_names_file_and_field(tmp_path):
    p = write(tmp_path, 'name = "x"\n[initial]\nalt = 500.0\naltitude = 3\n')
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert "bad.toml" in str(e.value) and "initial.altitude" in str(e.value)
    assert "unknown key" in str(e.value)


def test_wrong_type_names_field(tmp_path):
    p = write(tmp_path, 'name = "x"\n[[plan]]\nt = 1.0\n[[plan]]\nt = 2.0\nheading_deg = "east"\n')
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert "plan[1].heading_deg" in str(e.value) and "expected a number" in str(e.value)


def test_bool_is_not_a_number(tmp_path):
    p = write(tmp_path, 'name = "x"\nduration = true\n')
    with pytest.raises(ConfigError, match="duration: expected a number"):
        load_scenario(p)


def test_degrees_are_converted_at_the_edge(tmp_path):
    p = write(tmp_path, 'name = "x"\n[initial]\nheading_deg = 90.0\nlat_deg = 45.0\n')
    sc = load_scenario(p)
    assert sc.initial.heading == pytest.approx(math.pi / 2)
    assert sc.initial.lat == pytest.approx(math.pi / 4)


def test_angle_given_twice_is_an_error(tmp_path):
    p = write(tmp_path, 'name = "x"\n[initial]\nheading_deg = 90.0\nheading = 1.0\n')
    with pytest.raises(ConfigError, match="given twice"):
        load_scenario(p)


def test_syntax_error_and_missing_file(tmp_path):
    p = write(tmp_path, 'name = "x\n')
    with pytest.raises(ConfigError, match="bad.toml.*not valid TOML"):
        load_scenario(p)
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="unknown scenario.*paper-200s"):
        load_scenario("no-such-scenario")


def test_value_checks_in_dataclasses_are_located(tmp_path):
    p = write(tmp_path, 'name = "x"\ndt = 0.05\n')
    with pytest.raises(ConfigError, match=r"bad.toml: .*dt must be in"):
        load_scenario(p)
    p = write(tmp_path, 'name = "x"\n[turbulence]\nintensity = "heavy"\n')
    with pytest.raises(ConfigError, match="turbulence.*heavy"):
        load_scenario(p)


def test_aircraft_errors(tmp_path):
    p = write(tmp_path, 'name = "a"\n[mass]\nmass = 1.0\nIxx = 1.0\nIyy = 1.0\nIzz = 1.0\n'
                        '[geometry]\nS = 1.0\nb = 1.0\nc = 1.0\n[propulsion]\npower_max = 1.0\n'
                        '[aero.CL]\nalpah = 4.0\n', "plane.toml")
    with pytest.raises(ConfigError) as e:
        load_aircraft(p)
    assert "plane.toml" in str(e.value) and "aero.CL.alpah" in str(e.value)
    p = write(tmp_path, 'name = "a"\n[mass]\nmass = 1.0\nIxx = 1.0\nIyy = 1.0\nIzz = 1.0\n'
                        '[geometry]\nS = 1.0\nb = 1.0\nc = 1.0\n[aero.CL]\nalpha = 4.0\n', "plane.toml")
    with pytest.raises(ConfigError, match="plane.toml: propulsion: required field missing"):
        load_aircraft(p)
    with pytest.raises(ConfigError, match="unknown aircraft.*navion-nelson"):
        load_aircraft("cessna-999")
