"""airtwin campaign: the matrix, scores against the injected fault, parallel runs that repeat exactly, and
the same campaign on a (local) Dask cluster."""
import csv

import pytest

from airtwin.campaign import load_campaign, run_campaign
from airtwin.cli import main
from airtwin.dynamics.config import ConfigError

CAMPAIGN = """
name = "tiny"
scenarios = ["paper-200s"]
duration = 45.0
seeds = [1, 2]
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
