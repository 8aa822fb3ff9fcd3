"""What a twin is worth before a failure: an air-data loss replayed on a flight the fit did not use.

`airtwin identify` holds out the end of its (last) log, or takes the flights given with `--validate
LOGDIR`, and replays on each the loss of every Pitot and vane from t_loss to the end, with the estimator
and the twin, against the same flight estimated with its air data (the reference: a real log has no
truth). Reported per flight (TwinValidation): the TAS, alpha and beta RMSE and largest error over the
loss, how long it lasted, how often the reference lay inside the replay's 2-sigma, and ground speed less
the wind frozen at the loss (the fallback a twin must beat).

The replay also calibrates the twin's model error (Aircraft.model_error): the fit measures it from its
residuals, and the estimator's outage sigmas follow from it. The errors over the replay in those sigmas,
z = rms(error / sigma) per quantity, say how far off they are. The longitudinal rows (X and Z force,
pitching moment) are scaled by the larger z of TAS and alpha, the lateral ones (Y force, rolling and
yawing moment) by beta's (clipped to MODEL_ERROR_SCALE): the worse-covered quantity's sigmas come out
right, the other's, which also hold the wind's, on the safe side.
"""
from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from airtwin.dynamics.aircraft import Aircraft
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator, horizontal_rms
from airtwin.graph.outputs import Estimate

AIR_DATA_STREAMS = ("pitot", "vanes")
# the calibration's range of the model error's scale [-]: a replay of a few minutes holds few independent
# errors (they are correlated over tens of seconds), and the over-confident twin is the dangerous one, so
# it may widen the model error freely but narrow it by half at most
MODEL_ERROR_SCALE = (0.5, 4.0)
MIN_LOSS = 30.0                    # a replayed loss shorter than this is not worth reporting [s]


@dataclass(frozen=True)
class TwinValidation:
    """One flight's replayed air-data loss: RMSE and largest error of TAS [m/s], alpha and beta [deg] from
    t_loss [s] for duration [s], the share of keyframes whose reference lies within the replay's 2-sigma
    [-], the frozen-wind fallback's TAS RMSE [m/s], z: rms(error / sigma) of TAS, alpha, beta [-], and the
    horizontal gusts' rms the replay learned before its loss [m/s] (the air its outage's wind model met)."""

    folder: str
    t_loss: float
    duration: float
    tas_rmse: float
    tas_max: float
    alpha_rmse_deg: float
    beta_rmse_deg: float
    tas_in_2sigma: float
    alpha_in_2sigma: float
    beta_in_2sigma: float
    frozen_wind_tas_rmse: float
    z: tuple[float, float, float]
    gust_sigma_h: float = math.nan

    def line(self) -> str:
        """One line for a person: what the loss would have cost, and what the twin claimed."""
        return (f"{self.folder}: all air data lost from {self.t_loss:.0f} s for {self.duration / 60:.1f} min: "
                f"TAS RMSE {self.tas_rmse:.2f} m/s (largest {self.tas_max:.1f}), alpha {self.alpha_rmse_deg:.2f} "
                f"deg, beta {self.beta_rmse_deg:.2f} deg; within 2 sigma {self.tas_in_2sigma:.0%} / "
                f"{self.alpha_in_2sigma:.0%} / {self.beta_in_2sigma:.0%}; ground speed less the frozen wind "
                f"{self.frozen_wind_tas_rmse:.2f} m/s")

    def verdict(self) -> str | None:
        """A warning when the twin did not beat the kinematic fallback on this replay; else None."""
        if not self.tas_rmse >= self.frozen_wind_tas_rmse:
            return None
        return (f"{self.folder}: on the replayed loss the twin's TAS ({self.tas_rmse:.2f} m/s RMSE) is no better "
                f"than ground speed less the wind frozen at the loss ({self.frozen_wind_tas_rmse:.2f} m/s): where "
                "the wind holds, the twin adds nothing to it (the estimator weighs the two; a longer or more "
                "varied identification flight would help: see the unexcited axes)")


def without_air_data(log_, t_loss: float):
    """A copy of the log whose Pitot and vane streams end at t_loss [s] (the log itself unchanged)."""
    cut = copy.copy(log_)
    cut.streams = dict(log_.streams)
    for s in AIR_DATA_STREAMS:
        if s in cut.streams:
            keep = np.asarray(cut.streams[s]["t"]) < t_loss
            cut.streams[s] = {k: np.asarray(v)[keep] for k, v in cut.streams[s].items()}
    return cut


def validate_twin(log_, twin: Aircraft, t_loss: float, reference: Estimate | None = None,
                  cfg: EstimatorConfig = EstimatorConfig()) -> tuple[TwinValidation, Estimate]:
    """Replay the loss of every air-data stream from t_loss [s] on the log with the twin; score against
    the reference (the Estimate with the air data, its twin's rows' rms over the whole flight in its info;
    computed when not given). Returns the validation and the reference, so that another twin can be
    scored against the same."""
    if reference is None:
        reference = Estimator(log_, twin, dataclasses.replace(cfg, twin_model_error_learn_time=math.inf)).run()
    replay = Estimator(without_air_data(log_, t_loss), twin, cfg).run()
    rep = replay.columns
    ref = reference.columns
    t = np.asarray(rep["t"])
    sel = t >= t_loss
    if not sel.any():
        raise ValueError(f"{log_.folder}: no keyframe after the replayed loss at {t_loss:.1f} s")
    rt = np.asarray(ref["t"])
    k = np.clip(np.searchsorted(rt, t[sel] - 1e-9), 0, len(rt) - 1)
    out = {}
    for q in ("tas", "alpha", "beta"):
        e = np.asarray(rep[q])[sel] - np.asarray(ref[q])[k]
        s = np.asarray(rep[q + "_sigma"])[sel]
        ok = np.isfinite(e) & np.isfinite(s) & (s > 0)
        e, s = e[ok], s[ok]
        out[q] = (float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))), float(np.mean(np.abs(e) <= 2 * s)),
                  float(np.sqrt(np.mean((e / s) ** 2))))
    i0 = max(int(np.searchsorted(t, t_loss)) - 1, 0)
    w = np.array([rep["wn"][i0], rep["we"][i0], rep["wd"][i0]])
    v = np.column_stack([rep["vn"], rep["ve"], rep["vd"]])[sel]
    fz = np.linalg.norm(v - w, axis=1) - np.asarray(ref["tas"])[k]
    deg = math.degrees
    val = TwinValidation(str(log_.folder), float(t_loss), float(t[sel][-1] - t_loss), out["tas"][0], out["tas"][1],
                         deg(out["alpha"][0]), deg(out["beta"][0]), out["tas"][2], out["alpha"][2], out["beta"][2],
                         float(np.sqrt(np.mean(fz * fz))), (out["tas"][3], out["alpha"][3], out["beta"][3]),
                         gust_sigma_h(replay))
    return val, reference


def calibrated(twin: Aircraft, validations: list[TwinValidation]) -> tuple[Aircraft, tuple[float, float]]:
    """(the twin with its model error scaled, the scales (longitudinal, lateral)): the longitudinal rows by
    the largest z of TAS and alpha over the validations, the lateral rows by beta's, each clipped to
    MODEL_ERROR_SCALE; as it is without a model error or validations."""
    if twin.model_error is None or not validations:
        return twin, (1.0, 1.0)

    def scale(z):
        return float(np.clip(z, *MODEL_ERROR_SCALE)) if math.isfinite(z) else 1.0
    k_lon = scale(max(max(v.z[0], v.z[1]) for v in validations))
    k_lat = scale(max(v.z[2] for v in validations))
    me = twin.model_error
    f, m = me.force, me.moment   # X Y Z; L M N
    return dataclasses.replace(twin, model_error=dataclasses.replace(
        me, force=(f[0] * k_lon, f[1] * k_lat, f[2] * k_lon), moment=(m[0] * k_lat, m[1] * k_lon, m[2] * k_lat))), \
        (k_lon, k_lat)


def holdout_start(log_, share: float) -> float:
    """The time [s] from which the last `share` of the log's IMU span is held out."""
    t = np.asarray(log_.stream("imu")["t"])
    return float(t[0] + (1.0 - share) * (t[-1] - t[0]))


def loss_time(log_, share: float = 0.2, least: float = 60.0) -> float:
    """Where a validation flight's replayed loss starts [s]: after `share` of its span, at least `least`
    seconds in (the twin's corrections learn before it)."""
    t = np.asarray(log_.stream("imu")["t"])
    return float(t[0] + max(least, share * (t[-1] - t[0])))


def identify_validated(logs: list, prior: Aircraft, cfg=None, validate: list | None = None, holdout: float = 0.3,
                       on_log=None):
    """(identified twin, fits, validations, model-error scales (longitudinal, lateral)): airtwin identify
    with its validation.

    - validate (other flights): the twin fitted on every log is replayed on each, its loss at loss_time;
    - else, with two logs or more: the twin of all but the last is replayed on the last;
    - else (one log): the twin of its first 1 - holdout is replayed on it from there.
    Then the twin of every log is the result, its model error calibrated by the replays (calibrated) and
    their figures in its `validation` table. holdout 0: no validation."""
    from airtwin.identification import IdentifyConfig, identify_logs

    cfg = cfg or IdentifyConfig()
    ident, fits = identify_logs(logs, prior, cfg, on_log=on_log)
    if validate:
        targets, twin = [(lg, loss_time(lg)) for lg in validate], ident
    elif holdout <= 0:
        return with_measured_rows(ident, logs), fits, [], (1.0, 1.0)
    elif len(logs) > 1:
        twin = identify_logs(logs[:-1], prior, cfg)[0]
        targets = [(logs[-1], loss_time(logs[-1]))]
    else:
        t_h = holdout_start(logs[0], holdout)
        end = float(np.asarray(logs[0].stream("imu")["t"])[-1])
        if end - t_h < MIN_LOSS:
            return with_measured_rows(ident, logs), fits, [], (1.0, 1.0)
        twin = identify_logs(logs, prior, dataclasses.replace(cfg, exclude=tuple(cfg.exclude) + ((t_h, end + 1.0),)))[0]
        targets = [(logs[0], t_h)]
    vals, from_flight, scores, refs = _replays(targets, twin)
    ident, k = calibrated(ident, vals)
    ident = with_row_rms(ident, refs)
    table = {"flights": float(len(vals)), "duration_s": float(np.mean([v.duration for v in vals])),
             "tas_rmse": float(np.sqrt(np.mean([v.tas_rmse ** 2 for v in vals]))),
             "alpha_rmse_deg": float(np.sqrt(np.mean([v.alpha_rmse_deg ** 2 for v in vals]))),
             "beta_rmse_deg": float(np.sqrt(np.mean([v.beta_rmse_deg ** 2 for v in vals]))),
             "tas_max": float(max(v.tas_max for v in vals)),
             "frozen_wind_tas_rmse": float(np.sqrt(np.mean([v.frozen_wind_tas_rmse ** 2 for v in vals]))),
             "model_error_scale_longitudinal": k[0], "model_error_scale_lateral": k[1],
             "gust_from_flight": float(from_flight), "tas_rmse_configured_gusts": scores[False],
             "tas_rmse_flight_gusts": scores[True]}
    gust = [v.gust_sigma_h for v in vals if math.isfinite(v.gust_sigma_h)]
    if gust:   # the air the choice of gusts was made in: the replays' before their loss
        table["gust_sigma_h"] = float(np.sqrt(np.mean(np.square(gust))))
    return dataclasses.replace(ident, validation=table), fits, vals, k


def gust_sigma_h(est: Estimate) -> float:
    """The horizontal gusts' rms [m/s] an estimate learned while air data were fused; nan where it did not."""
    g = est.info.get("wind_gust_sigma")
    return horizontal_rms(g) if g is not None else math.nan


def with_row_rms(twin: Aircraft, references: list[Estimate]) -> Aircraft:
    """The twin with its model error's yardstick (ModelError.force_rms, moment_rms): its rows' rms on the
    references (Estimates with the air data), pooled by the seconds each measured; as it is without a
    model error or a reference that measured them."""
    got = [(np.asarray(r.info["twin_row_rms"]), r.info["twin_row_seconds"]) for r in references
           if r.info.get("twin_row_rms") is not None]
    if twin.model_error is None or not got:
        return twin
    w = np.array([s for _, s in got])
    rms = np.sqrt(np.sum([r * r * s for r, s in got], axis=0) / w.sum())
    if not np.all(rms > 0):
        return twin
    return dataclasses.replace(twin, model_error=dataclasses.replace(
        twin.model_error, force_rms=tuple(float(x) for x in rms[:3]), moment_rms=tuple(float(x) for x in rms[3:])))


def with_measured_rows(twin: Aircraft, logs: list, cfg: EstimatorConfig = EstimatorConfig()) -> Aircraft:
    """The twin with its model error's yardstick measured on logs (with their air data): what airtwin
    identify does when it does not validate."""
    cfg = dataclasses.replace(cfg, twin_model_error_learn_time=math.inf, covariance=False)
    return with_row_rms(twin, [Estimator(lg, twin, cfg).run() for lg in logs]) if twin.model_error else twin


def _replays(targets: list, twin: Aircraft) -> tuple[list[TwinValidation], bool, dict, list]:
    """(the replays, whether the outage's gusts are the flight's own, {flag: TAS RMSE [m/s]}, the
    references): each target's loss replayed twice, with the configured gusts and with the flight's
    (EstimatorConfig.wind_gust_from_flight), against one reference; the wind model with the smaller TAS
    error over all replays is kept, and its replays."""
    runs, refs = {}, [None] * len(targets)   # the references have air data: the same for both
    for flag in (False, True):
        cfg = EstimatorConfig(wind_gust_from_flight=flag)
        runs[flag] = []
        for i, (lg, t0) in enumerate(targets):
            val, refs[i] = validate_twin(lg, twin, t0, refs[i], cfg)
            runs[flag].append(val)
    score = {flag: float(np.sqrt(np.mean([v.tas_rmse ** 2 for v in runs[flag]]))) for flag in (False, True)}
    best = score[True] < score[False]
    return runs[best], best, score, refs
