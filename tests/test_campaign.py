"""airtwin campaign: the matrix, scores against the injected fault, parallel runs that repeat exactly, and
the same campaign on a (local) Dask cluster."""
import csv
import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from airtwin.campaign import load_campaign, run_campaign
from airtwin.cli import main
from airtwin.dynamics.config import ConfigError

# the monitor decides from its settle time plus its channels' arming time on: a short flight settles early
CAMPAIGN = """
name = "tiny"
scenarios = ["paper-200s"]
duration = 45.0
seeds = [1, 2]
[monitor]
settle_time = 5.0
[[faults]]
spec = "pitot:bias@38:magnitude={m}"
magnitudes = [10.0]
[[faults]]
spec = "none"
"""


@pytest.fixture
def campaign_file(tmp_path):
    f = tmp_path / "tiny.toml"
    f.write_text(CAMPAIGN)
    return f


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """The tiny campaign run once on two local workers: (campaign, its runs, the output folder)."""
    tmp = tmp_path_factory.mktemp("campaign")
    f = tmp / "tiny.toml"
    f.write_text(CAMPAIGN)
    camp = load_campaign(f)
    return camp, run_campaign(camp, tmp / "a", jobs=2, progress=False), tmp / "a"


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_campaign_runs_scores_and_repeats_exactly(tmp_path, tiny_runs):
    camp, a, out_a = tiny_runs
    assert [r["fault"] for r in camp.runs()] == ["pitot:bias@38:magnitude=10.0"] * 2 + ["none"] * 2
    assert [r["run"] for r in a] == ["0000", "0001", "0002", "0003"]
    biased, clean = a[:2], a[2:]
    # a 10 m/s sudden bias is caught within 0.5 s and named; the fault-free flights raise nothing
    assert all(r["detected"] and r["delay_s"] <= 0.5 and r["named"] == "pitot_1" and r["isolation_correct"]
               for r in biased), biased
    assert all(r["false_alarms"] == 0 and not r["detected"] for r in clean), clean
    assert all(r["tas_max_error_after"] < 3.0 for r in biased)
    # one worker instead of two repeats the runs exactly (the first two: each run is independent)
    run_campaign(camp, tmp_path / "b", jobs=1, progress=False, limit=2)
    assert _rows(tmp_path / "b" / "runs.csv") == _rows(out_a / "runs.csv")[:2]
    summary = (out_a / "summary.md").read_text()
    assert "| pitot:bias | 10 | 2 | 100 % |" in summary and "| none | - | 2 |" in summary


def test_campaign_on_a_local_dask_cluster(tmp_path, tiny_runs):
    distributed = pytest.importorskip("dask.distributed")
    camp, _, out_a = tiny_runs
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        run_campaign(camp, tmp_path / "dask", scheduler=cl.scheduler_address, progress=False, limit=2)
    assert _rows(tmp_path / "dask" / "runs.csv") == _rows(out_a / "runs.csv")[:2]


def test_a_run_that_fails_is_recorded_and_the_campaign_goes_on(tmp_path, campaign_file):
    from airtwin.campaign import run_safe
    camp = load_campaign(campaign_file)
    spec = dict(camp.runs()[0], scenario="no-such-scenario")
    r = run_safe(spec)
    assert r["error"] and "no-such-scenario" in r["error"] and r["detected"] is False


def test_a_bad_campaign_file_names_the_field(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\nscenarios = ["paper-200s"]\nseeds = [1]\n[[faults]]\nspec = "pitot:melted@10"\n')
    with pytest.raises(ConfigError, match="faults\\[0\\].spec"):
        load_campaign(f)
    assert main(["campaign", str(f), "-o", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("airtwin: error:") and "bad.toml" in err and "Traceback" not in err
    f.write_text('name = "x"\nscenarios = ["paper-200s"]\nseeds = [1]\n')
    with pytest.raises(ConfigError, match="faults"):
        load_campaign(f)


def test_campaign_with_baselines_scores_the_autopilots_checks_and_the_ekf(tmp_path, campaign_file):
    """baselines = true: the same run also through the paper's EKF and the PX4- and ArduPilot-style checks;
    a 10 m/s bias is caught by airtwin first (PX4: about 3 s, ArduPilot: about 4.4 s, peers.md)."""
    text = campaign_file.read_text().replace('seeds = [1, 2]', 'seeds = [1]\nbaselines = true')
    f = tmp_path / "bl.toml"
    f.write_text(text)
    res = run_campaign(load_campaign(f), tmp_path / "out", jobs=1, progress=False)
    biased = res[0]
    assert biased["detected"] and biased["px4_detected"] and biased["ardupilot_detected"], biased
    assert biased["delay_s"] < biased["px4_delay_s"] < biased["ardupilot_delay_s"], biased
    assert 2.5 < biased["px4_delay_s"] < 4.0 and 3.5 < biased["ardupilot_delay_s"] < 5.5, biased
    assert res[1]["px4_false_alarms"] == 0 and res[1]["ardupilot_false_alarms"] == 0
    for r in res:  # both navigation solutions scored, the smoother at least as good as the EKF here
        assert 0 < r["airtwin_vel_rmse"] <= r["ekf_vel_rmse"] and 0 < r["airtwin_att_rmse_deg"] <= r["ekf_att_rmse_deg"]
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "PX4 detected" in md and "Navigation against truth" in md
    header = _rows(tmp_path / "out" / "summary.csv")[0]
    assert "px4_median_delay_s" in header and "ekf_vel_rmse" in header
    # one command turns the folder into the report, Markdown and one static HTML page
    assert main(["report", str(tmp_path / "out"), "-o", str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "PX4 detected" in md and "![detection timelines](timelines.png)" in md
    for png in ("timelines.png", "accuracy.png", "false_alarms.png"):
        assert (tmp_path / "rep" / png).stat().st_size > 10000
    page = (tmp_path / "rep" / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3 and "<table>" in page


def test_report_of_a_folder_that_is_neither_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    assert main(["report", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "neither a campaign folder" in err and "Traceback" not in err


def test_campaign_with_an_air_data_outage_scores_every_airspeed_source(tmp_path):
    """outage = T: the Pitot and vane streams end at T; airtwin, --no-twin and the synthetic airspeeds are
    scored from T on against truth, nothing is to detect, and the report plots the outage."""
    f = tmp_path / "out.toml"
    f.write_text('name = "outage"\nscenarios = ["paper-200s"]\nduration = 100.0\nseeds = [1]\nbaselines = true\n'
                 'outage = 60.0\n[[faults]]\nspec = "none"\n')
    (r,) = run_campaign(load_campaign(f), tmp_path / "out", jobs=1, progress=False)
    assert r["error"] is None and r["baseline_error"] is None, r
    assert r["kind"] == "air_data:outage" and r["t_fault"] == 60.0 and r["detected"] is None
    assert r["false_alarms"] == 0 and r["px4_false_alarms"] == 0 and r["ardupilot_false_alarms"] == 0
    assert r["px4_detected"] is None and r["delay_s"] is None and r["monitored_s"] == pytest.approx(60.0 - 30.0, abs=1.0)
    assert 0 < r["outage_airtwin_tas_rmse"] < 1.0 and 0 < r["outage_airtwin_alpha_rmse_deg"] < 0.5, r
    for col in ("outage_no_twin_tas_rmse", "outage_gs_minus_wind_tas_rmse", "outage_pitch_table_tas_rmse",
                "outage_thrust_table_tas_rmse", "outage_no_twin_beta_rmse_deg"):
        assert 0 < r[col] < 30, (col, r[col])
    ser = r["outage_series"]
    assert len(ser["t"]) == 101 and set(ser) >= {"airtwin", "no_twin", "gs_minus_wind", "pitch_table"}
    # the series is the error against truth: its RMS from the loss matches the scored RMSE (1 Hz vs 10 Hz)
    import numpy as np
    e = np.array(ser["airtwin"], dtype=float)[np.array(ser["t"]) >= 60.0]
    assert np.sqrt(np.mean(e ** 2)) == pytest.approx(r["outage_airtwin_tas_rmse"], rel=0.5)
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "All air data lost" in md and "groundspeed minus the last wind" in md
    assert main(["report", str(tmp_path / "out"), "-o", str(tmp_path / "rep")]) == 0
    rep = (tmp_path / "rep" / "report.md").read_text()
    assert "![airspeed through the outage](outage.png)" in rep and "timelines.png" not in rep
    assert (tmp_path / "rep" / "outage.png").stat().st_size > 20000


def test_an_outage_with_faults_or_too_late_is_refused(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\nscenarios = ["paper-200s"]\nduration = 100.0\nseeds = [1]\noutage = 80.0\n'
                 '[[faults]]\nspec = "none"\n')
    with pytest.raises(ConfigError, match="outage"):
        load_campaign(f)
    f.write_text('name = "x"\nscenarios = ["paper-200s"]\nseeds = [1]\noutage = 50.0\n'
                 '[[faults]]\nspec = "pitot:bias@30:magnitude=3"\n')
    with pytest.raises(ConfigError, match="faults"):
        load_campaign(f)


# ------------------------------------------------------------------ generalization sets

GENERAL = """
name = "general"
engine = "jsbsim"
models = ["c172p", "DHC6"]
priors = {c172p = "jsbsim-c172x-power", DHC6 = "jsbsim-DHC6-power"}
twins = ["prior", "identified", "none", "prior:jsbsim-c172p-power"]
scenarios = ["survey-20min"]
duration = 300.0
plan = "random"
wind = "random"
turbulence = ["light", "moderate"]
seeds = [1, 2]
sensor_table = false
prop_speed = false
[[faults]]
spec = "none"
[[faults]]
spec = "pitot:bias@150:magnitude={m}"
magnitudes = [3.0, 10.0]
"""


def _write(tmp_path, text, name="c.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def _load_text(text):
    with tempfile.TemporaryDirectory() as d:
        return load_campaign(_write(Path(d), text))


def _with(text: str, change: str) -> str:
    """A campaign text with the top-level keys of change replaced by change's lines (a [table] goes at the end)."""
    if change.startswith("["):
        return text + change + "\n"
    keys = {ln.split(" = ")[0] for ln in change.splitlines()}
    lines = [ln for ln in text.splitlines() if ln.split(" = ")[0] not in keys]
    i = next(k for k, ln in enumerate(lines) if ln.startswith("["))
    return "\n".join(lines[:i] + change.splitlines() + lines[i:]) + "\n"


def test_the_generalization_fields_parse_into_run_dimensions(tmp_path):
    pytest.importorskip("jsbsim")
    camp = load_campaign(_write(tmp_path, GENERAL))
    runs = camp.runs()
    # turbulence x (none + 2 magnitudes) x seeds x models x twins; the models and twins vary fastest
    assert len(runs) == 2 * 3 * 2 * 2 * 4
    assert [(r["model"], r["twin"]) for r in runs[:8]] == [(m, t) for m in camp.models for t in camp.twins]
    by = {(r["model"], r["twin"]): r for r in runs[:8]}
    assert by["c172p", "prior"]["prior"] == "jsbsim-c172x-power" and by["DHC6", "prior"]["prior"] == "jsbsim-DHC6-power"
    assert by["DHC6", "prior:jsbsim-c172p-power"]["prior"] == "jsbsim-c172p-power"
    # the identification starts from the first prior twin's aircraft of that model
    assert by["DHC6", "identified"]["identify_prior"] == "jsbsim-DHC6-power"
    assert all(r["engine"] == "jsbsim" and r["plan"] == r["wind"] == "random" and not r["sensor_table"]
               and not r["prop_speed"] for r in runs)
    assert len({r["run"] for r in runs}) == len(runs)
    # without the new fields a campaign is what it was: one twin from twin_error, no model
    old = load_campaign(_write(tmp_path, CAMPAIGN, "old.toml"))
    assert {(r["model"], r["twin"], r["engine"], r["plan"]) for r in old.runs()} == {(None, "perturbed", "airtwin",
                                                                                     "scenario")}


@pytest.mark.parametrize("change, field", [
    ('engine = "xplane"', "engine"),
    ('plan = "zigzag"', "plan"),
    ('wind = 12.0', "wind"),
    ('sensor_table = "no"', "sensor_table"),
    ('prop_speed = 0', "prop_speed"),
    ('identify_duration = 20.0', "identify_duration"),
    ('twins = ["perfect"]', r"twins\[0\]"),
    ('twins = ["prior:no-such-aircraft"]', r"twins\[0\]"),
    ('twins = ["prior:jsbsim-c172p"]', r"twins\[0\]"),     # its thrust needs the propeller speeds dropped here
    ('twins = ["none", "none"]', "twins"),
    ('twins = ["prior"]\npriors = {c172p = "jsbsim-c172x-power"}', r"twins\[0\]"),   # DHC6 has no prior
    ('priors = {c182 = "jsbsim-c172p-power"}', r"priors\.c182"),
    ('identify_prior = "jsbsim-DHC6"', "identify_prior"),
    ('twin_error = false', "twin_error"),              # twins given: twin_error has no say
    ('models = ["c172p", "no-such-model"]', r"models\[1\]"),
    ('models = []', "models"),
    ('[monitor]\nsettle_tme = 3.0', r"monitor\.settle_tme"),
])
def test_a_bad_generalization_field_names_it(tmp_path, change, field):
    pytest.importorskip("jsbsim")
    text = _with(_with(GENERAL, 'twins = ["none"]'), change)
    with pytest.raises(ConfigError, match=field):
        load_campaign(_write(tmp_path, text))


def test_models_need_the_jsbsim_engine(tmp_path):
    with pytest.raises(ConfigError, match="models"):
        load_campaign(_write(tmp_path, CAMPAIGN.replace('seeds = [1, 2]', 'seeds = [1]\nmodels = ["c172p"]')))
    with pytest.raises(ConfigError, match="twins"):   # "prior" alone stands for a JSBSim model's prior
        load_campaign(_write(tmp_path, CAMPAIGN.replace('seeds = [1, 2]', 'seeds = [1]\ntwins = ["prior"]')))


def test_dropping_the_sensor_table_leaves_the_instruments_at_the_cg(tmp_path):
    """sensor_table = false: the estimator finds no lever arms, vane gains, TAT recovery, channel lags or GPS
    delay in the log (a converted log's installation), where the realistic instruments have them all."""
    from airtwin.campaign import measure_and_log, strip_log
    from airtwin.dynamics.scenario import load_scenario
    from airtwin.dynamics.simulate import simulate
    from airtwin.graph.keyframes import channel_lag, gps_delay
    from airtwin.graph.rows import SENSOR_PLACES, Installation

    sc = load_scenario("paper-200s")
    flight = simulate(dataclasses.replace(sc, duration=10.0, plan=()))
    spec = {"sensors": "realistic", "pitot_count": None, "seed": 1}
    _, full = measure_and_log(flight, spec, [])
    _, bare = measure_and_log(flight, dict(spec, sensor_table=False), [])
    inst, cg = Installation.from_meta(full.meta), Installation.from_meta(bare.meta)
    assert any(np.linalg.norm(inst.arm[p]) > 0.1 for p in SENSOR_PLACES)        # the realistic suite's arms ...
    assert inst.recovery < 1.0 and channel_lag(full.meta, "pitot") > 0 and gps_delay(full.meta) > 0
    assert all(np.all(cg.arm[p] == 0.0) for p in SENSOR_PLACES)                 # ... gone: all at the CG, ideal
    assert (cg.upwash, cg.sidewash, cg.recovery) == (0.0, 0.0, 1.0)
    assert channel_lag(bare.meta, "pitot") == 0.0 and gps_delay(bare.meta) == 0.0 and "sensors" not in bare.meta
    # the measurements themselves are the same: only what the log says about its instruments went
    assert all(np.array_equal(full.streams[s][c], bare.streams[s][c]) for s in full.streams for c in full.streams[s])
    assert strip_log(tmp_path, True, True) == tmp_path   # nothing to strip: the folder untouched


def test_twin_events_are_neither_detections_nor_false_alarms():
    from airtwin.campaign import score_events
    from airtwin.graph.monitor import Event

    events = [Event(40.0, "twin", "degraded", "x"), Event(55.0, "alpha_vane", "failed", "cusum"),
              Event(61.0, "twin", "degraded", "x"), Event(61.0, "twin", "failed", "x"),
              Event(62.0, "pitot_1", "failed", "instant"), Event(70.0, "pitot_1", "readmitted", "")]
    s = score_events(events, t_fault=60.0, t_clear=math.inf, affected={"pitot_1"})
    assert s.detection.sensor == "pitot_1" and s.detection.t == 62.0     # the twin's events before it: none
    assert s.false_alarms == 1 and s.twin_degraded == 2 and s.readmissions == 1   # the vane before the fault
    fault_free = score_events(events[:1] + events[2:4], t_fault=math.inf, t_clear=math.inf, affected=set())
    assert fault_free.false_alarms == 0 and fault_free.detection is None and fault_free.twin_degraded == 2


JSBSIM_RUN = """
name = "jsb"
engine = "jsbsim"
models = ["c172p"]
twins = ["exact", "none"]
scenarios = ["survey-20min"]
duration = 75.0
plan = "random"
wind = "random"
turbulence = ["light"]
seeds = [4]
sensor_table = false
prop_speed = false
[monitor]
settle_time = 20.0
[[faults]]
spec = "pitot:bias@55:magnitude=10.0"
"""


def test_a_jsbsim_run_on_a_converted_style_log_is_scored_per_twin(tmp_path):
    """JSBSim's c172p on a routine plan, the log without its sensor table and propeller speeds; the twin
    exact (its propeller thrust model replaced by the rated power's: no speeds to feed it) and none. Both
    runs fly, estimate and are scored (how well the monitor does on such a flight is what a campaign
    measures, not this test); runs.csv and the summaries carry the model and the twin."""
    pytest.importorskip("jsbsim")
    res = run_campaign(load_campaign(_write(tmp_path, JSBSIM_RUN)), tmp_path / "out", jobs=1, progress=False)
    assert [(r["model"], r["twin"], r["error"]) for r in res] == [("c172p", "exact", None), ("c172p", "none", None)]
    for r in res:
        assert r["kind"] == "pitot:bias" and r["t_fault"] == 55.0 and isinstance(r["detected"], bool)
        assert r["flight_s"] == pytest.approx(75.0, abs=0.2) and r["monitored_s"] == pytest.approx(55.0, abs=0.2)
        assert 0 < r["tas_rmse_before"] < 2.0, r          # the airspeed estimated, near truth before the fault
        assert r["twin_degraded"] >= 0 and r["simulate_s"] > 0 and r["estimate_s"] > 0
    assert res[0]["twin_aircraft"] == "jsbsim-c172p" and res[1]["twin_aircraft"] is None
    rows = _rows(tmp_path / "out" / "runs.csv")
    assert {"model", "twin", "twin_degraded"} <= set(rows[0]) and [r["twin"] for r in rows] == ["exact", "none"]
    summary = _rows(tmp_path / "out" / "summary.csv")
    assert [(r["model"], r["twin"], r["runs"]) for r in summary] == [("c172p", "exact", "1"), ("c172p", "none", "1")]
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| fault | magnitude | twin | runs |" in md and "Per twin, over every fault:" in md
    assert "| none | 1 | " in md and "no sensor table" in md and "no propeller speeds" in md


def test_a_jsbsim_model_that_cannot_fly_fails_its_runs_in_one_line():
    pytest.importorskip("jsbsim")
    from airtwin.campaign import run_safe

    for model in ("pc7", "t6texan2"):   # no trim at the scenario's speed; no propeller speed to record
        spec = dict(_load_text(JSBSIM_RUN).runs()[1], model=model)
        r = run_safe(spec)
        assert r["error"].startswith("JSBSimError: JSBSim " + model) and "\n" not in r["error"], r["error"]
        assert r["model"] == model and r["twin"] == "none" and r["detected"] is False


def test_an_identified_twin_comes_from_another_flight_and_is_shared(tmp_path):
    """The twin "identified": airtwin identify on another routine flight of the same aircraft (another seed,
    hence another plan and wind; the same instruments), from the prior; its mass and geometry the prior's,
    its aerodynamics fitted; kept on disk and read back the same by the next run of that aircraft and seed."""
    pytest.importorskip("jsbsim")
    from airtwin.campaign import identified_twin, run_scenario, training_spec
    from airtwin.dynamics.aircraft import load_aircraft

    spec = _load_text(_with(JSBSIM_RUN, 'twins = ["identified"]\nidentify_prior = "jsbsim-c172p-power"\n'
                                        'identify_duration = 60.0\nduration = 60.0')).runs()[0]
    train = training_spec(spec)
    assert train["seed"] != spec["seed"] and train["sensor_table"] is False and train["prop_speed"] is False
    assert run_scenario(train).plan != run_scenario(spec).plan
    assert run_scenario(train).wind != run_scenario(spec).wind
    twin, info = identified_twin(spec, tmp_path / "cache")
    prior = load_aircraft("jsbsim-c172p-power")
    assert twin.mass == prior.mass and twin.geometry == prior.geometry and twin.propulsion.kind == "power"
    assert twin.aero != prior.aero and twin.aero_sigma and info["identify_cached"] is False and info["identify_s"] > 0
    again, info2 = identified_twin(spec, tmp_path / "cache")
    assert again == twin and info2["identify_cached"] is True and info2["identify_s"] == info["identify_s"]
    assert len(list((tmp_path / "cache").glob("*.toml"))) == 1


def test_the_shipped_generalization_campaigns(tmp_path):
    """The tuning and report sets fly different aircraft and seeds with the same options and faults (those
    of campaigns/detection.toml); the false-alarm set has at least 5 flight hours per twin."""
    pytest.importorskip("jsbsim")
    folder = Path(__file__).resolve().parents[1] / "campaigns"
    tune, report, fa = (load_campaign(folder / f"{n}.toml") for n in
                        ("generalization-tune", "generalization", "generalization-false-alarms"))
    detection = load_campaign(folder / "detection.toml")
    assert not set(tune.models) & set(report.models) and not set(tune.seeds) & set(report.seeds)
    assert not set(fa.seeds) & (set(tune.seeds) | set(report.seeds)) and set(fa.models) == set(report.models)
    for camp in (tune, report):
        assert {fc.spec for fc in camp.faults} == {fc.spec for fc in detection.faults} | {"none"}
    for camp in (tune, report, fa):
        assert camp.plan == camp.wind == "random" and not camp.sensor_table and not camp.prop_speed
        assert {t.split(":")[0] for t in camp.twins} == {"prior", "identified", "none"}
    assert {fc.spec for fc in fa.faults} == {"none"}
    for twin in fa.twins:
        assert sum(r["duration"] for r in fa.runs() if r["twin"] == twin) / 3600.0 >= 5.0


@pytest.mark.slow
def test_the_generalization_tuning_set_runs(tmp_path):
    """The first runs of campaigns/generalization-tune.toml (both aircraft, every twin, fault-free): no
    run fails, one identification per aircraft and seed."""
    pytest.importorskip("jsbsim")
    camp = load_campaign(Path(__file__).resolve().parents[1] / "campaigns" / "generalization-tune.toml")
    res = run_campaign(camp, tmp_path / "out", jobs=2, progress=False, limit=6)
    assert all(r["error"] is None for r in res), [r["error"] for r in res]
    assert {(r["model"], r["twin"]) for r in res} == {(m, t) for m in camp.models for t in camp.twins}
    assert len(list((tmp_path / "out" / "identified").glob("*.toml"))) == 2


def test_the_validation_span_scores_the_outage_over_as_long_as_the_replay():
    """The validation predicts an outage of its replay's length: the flight's error over its first as many
    seconds, not the whole outage's."""
    import numpy as np
    from airtwin.campaign import _span_rmse
    t = np.arange(0.0, 200.0, 0.1)
    truth = {"t": t, "tas": np.full_like(t, 50.0)}
    est = {"t": t, "tas": 50.0 + np.where(t < 70.0, 1.0, 3.0)}
    assert _span_rmse(est, truth, 60.0, 10.0) == pytest.approx(1.0)
    assert _span_rmse(est, truth, 60.0, 20.0) == pytest.approx(np.sqrt(5.0))
    assert _span_rmse(est, truth, 300.0, 20.0) is None
