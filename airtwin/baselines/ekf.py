"""Baseline: the source paper's navigation filter (section V), an extended Kalman filter with sequential
measurement update (SMU-EKF) over position, velocity, attitude and the IMU's accelerometer and gyro
biases, aided by GPS, magnetometer and barometer. A comparator for the airtwin smoother, not
part of it: no wind, no air data, no twin.

State: p (NED) [m], v (NED) [m/s], R (body FRD -> NED; the paper's quaternion, kept here as its matrix),
b_a [m/s^2], b_g [rad/s]. Error state (15): dp, dv, dtheta (body, R_true = R (I + [dtheta x])), db_a, db_g.

Strapdown at the IMU rate (f = f_m - b_a, w = w_m - b_g, g = (0, 0, g0)):
    p' = v        v' = R f + g        R' = R [w x]        b_a' = 0 + rw        b_g' = 0 + rw
Error dynamics: ddv' = -R [f x] dtheta - R db_a, dtheta' = -[w x] dtheta - db_g.

Measurements, each row a scalar update in turn (sequential update, the accumulated correction carried into
the next row's residual), at the keyframes of graph.keyframes (the same 10 Hz windows the smoother sees):
    GPS position   p + R r_gps                                   [m]     sigma gps_pos_sigma
    GPS velocity   v + R (w x r_gps)                             [m/s]   sigma gps_vel_sigma
    magnetometer   m_b / |m_b| = R^T m_n / |m_n| (WMM)           [-]     sigma sqrt(mag_sigma^2 / n + hard_iron^2) / |m|
Every row passes a gate (5 sigma, the rejected counted): a blocked static port does not drag the height.
The hard-iron and barometer floors enter as white noise at each epoch, so the filter averages them down
and is overconfident about them (they are biases); the paper's filter has no state for them either.
    barometer      h_p = alt0 - p_d + z0                          [m]     sigma sqrt(baro_sigma^2 / n + floor^2)
                   (z0: the mean offset to the filter's GPS-aided height over the first baro_zero_time)
The paper's filter has no hard-iron or barometer-bias state: their errors enter as noise (documented
floors). The same noise figures as graph.config.EstimatorConfig, so the comparison is of the methods.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from airtwin.dynamics.atmosphere import pressure_altitude
from airtwin.dynamics.earth import G0
from airtwin.dynamics.rotations import triad
from airtwin.graph.keyframes import build_keyframes, reference_field, start_fix
from airtwin.graph.outputs import OUTPUT_COLUMNS, Estimate
from airtwin.sensors.formats.flightlog import FlightLog, FlightLogError


@dataclass(frozen=True)
class EkfConfig:
    """The navigation EKF's noise figures: 1-sigma, SI units, rad (defaults: EstimatorConfig's)."""

    keyframe_rate: float = 10.0                                     # measurement epochs [Hz]
    accel_noise: float = 0.01                                       # [m/s^2] per IMU sample
    gyro_noise: float = 0.002                                       # [rad/s] per IMU sample
    accel_bias_rw: float = 2e-4                                     # [m/s^2/sqrt(s)]
    gyro_bias_rw: float = 2e-5                                      # [rad/s/sqrt(s)]
    gps_pos_sigma: tuple[float, float, float] = (1.5, 1.5, 3.0)     # [m]
    gps_vel_sigma: tuple[float, float, float] = (0.08, 0.08, 0.15)  # [m/s]
    mag_sigma: float = 200.0                                        # [nT] per sample
    hard_iron: float = 300.0                                        # [nT] uncalibrated residual, as noise
    baro_sigma: float = 0.3                                         # [m] per sample
    baro_floor: float = 1.0                                         # [m] barometer bias drift, as noise
    baro_zero_time: float = 10.0                                    # [s] the barometer's offset to the
                                                                    # GPS height: its mean over this first span
    gate: float = 5.0                                               # [sigma] a row beyond this is rejected (counted)
    # initial 1-sigma: position [m], velocity [m/s], roll/pitch, yaw [rad], biases
    p0: tuple[float, ...] = (3.0, 0.5, 0.05, 0.1, 0.1, 0.005)
    start_window: float = 1.0                                       # [s] the start's gravity direction:
                                                                    # the mean specific force over this


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _exp(phi):
    """Rotation matrix exp([phi x]) (Rodrigues)."""
    th = math.sqrt(float(phi @ phi))
    K = _skew(phi)
    if th < 1e-8:
        return np.eye(3) + K
    return np.eye(3) + (math.sin(th) / th) * K + ((1.0 - math.cos(th)) / th ** 2) * (K @ K)


class NavEkf:
    """The paper's SMU-EKF over a flight log; run() gives an Estimate with the navigation columns (air
    data and wind NaN) and their sigmas where the format has them."""

    def __init__(self, flight_log: FlightLog, cfg: EkfConfig = EkfConfig()):
        self.log, self.cfg = flight_log, cfg
        self.kfs, self.frame = build_keyframes(flight_log, cfg.keyframe_rate)
        imu = flight_log.stream("imu")
        self.imu_t = imu["t"]
        self.imu_f = np.column_stack([imu["ax"], imu["ay"], imu["az"]])
        self.imu_g = np.column_stack([imu["gx"], imu["gy"], imu["gz"]])
        sens = flight_log.meta.get("sensors", {})
        arms = sens.get("lever_arms", {}) if isinstance(sens, dict) else {}
        self.arm_gps = np.asarray(arms.get("gps", (0.0, 0.0, 0.0)), dtype=float).reshape(3)
        self.mag_scale, self.mag_dir = reference_field(flight_log, self.frame)
        self.counters: dict[str, float] = {}

    # ------------------------------------------------------------ filter steps

    def _propagate(self, i0: int, i1: int):
        """Strapdown and covariance from IMU sample i0 to i1 (each sample held over its interval)."""
        cfg = self.cfg
        p, v, R, ba, bg, P = self.p, self.v, self.R, self.ba, self.bg, self.P
        g = np.array([0.0, 0.0, G0])
        q = np.zeros(15)
        for i in range(i0, i1):
            dt = float(self.imu_t[i + 1] - self.imu_t[i])
            f = self.imu_f[i] - ba
            w = self.imu_g[i] - bg
            a = R @ f + g
            p = p + v * dt + 0.5 * a * dt * dt
            v = v + a * dt
            F = np.eye(15)
            F[0:3, 3:6] = np.eye(3) * dt
            F[3:6, 6:9] = -R @ _skew(f) * dt
            F[3:6, 9:12] = -R * dt
            F[6:9, 6:9] = _exp(-w * dt)
            F[6:9, 12:15] = -np.eye(3) * dt
            R = R @ _exp(w * dt)
            q[3:6] = (cfg.accel_noise * dt) ** 2
            q[6:9] = (cfg.gyro_noise * dt) ** 2
            q[9:12] = cfg.accel_bias_rw ** 2 * dt
            q[12:15] = cfg.gyro_bias_rw ** 2 * dt
            P = F @ P @ F.T
            P[np.diag_indices(15)] += q
        u, _, vt = np.linalg.svd(R)  # keep R a rotation against round-off
        self.p, self.v, self.R, self.P = p, v, u @ vt, 0.5 * (P + P.T)

    def _update(self, rows):
        """Sequential scalar updates; rows: (residual y - h(x), H row (15,), sigma). The correction found
        so far enters each later row's residual (y - h(x) - H dx); injected once at the end."""
        dx = np.zeros(15)
        P = self.P
        for r, H, s in rows:
            PH = P @ H
            S = float(H @ PH) + s * s
            nu = r - float(H @ dx)
            if nu * nu > self.cfg.gate ** 2 * S:  # a measurement the filter cannot believe (a blocked port)
                self.counters["rejected_rows"] = self.counters.get("rejected_rows", 0) + 1
                continue
            K = PH / S
            dx = dx + K * nu
            P = P - np.outer(K, PH)
        self.P = 0.5 * (P + P.T)
        self.p = self.p + dx[0:3]
        self.v = self.v + dx[3:6]
        self.R = self.R @ _exp(dx[6:9])
        self.ba = self.ba + dx[9:12]
        self.bg = self.bg + dx[12:15]

    def measurement_rows(self, kf):
        """The scalar rows of keyframe kf at the current state, each (residual y - h(x), H row (15,), sigma):
        GPS position [m] and velocity [m/s], the magnetometer's direction [-], the barometer [m] (after its
        zeroing span)."""
        cfg, R = self.cfg, self.R
        rows = []
        if kf.gps is not None:
            w = kf.omega - self.bg
            r = self.arm_gps
            pos = self.p + R @ r
            Hp = np.zeros((3, 15))
            Hp[:, 0:3] = np.eye(3)
            Hp[:, 6:9] = -R @ _skew(r)
            wr = np.cross(w, r)
            vel = self.v + R @ wr
            Hv = np.zeros((3, 15))
            Hv[:, 3:6] = np.eye(3)
            Hv[:, 6:9] = -R @ _skew(wr)
            Hv[:, 12:15] = R @ _skew(r)  # d(w x r)/d b_g = [r x]
            for j in range(3):
                rows.append((float(kf.gps["ned"][j] - pos[j]), Hp[j], cfg.gps_pos_sigma[j]))
            for j in range(3):
                rows.append((float(kf.gps["vel"][j] - vel[j]), Hv[j], cfg.gps_vel_sigma[j]))
            self.counters["gps_updates"] = self.counters.get("gps_updates", 0) + 1
        if kf.mag is not None and np.linalg.norm(kf.mag) > 0:
            um = kf.mag / np.linalg.norm(kf.mag)
            up = R.T @ self.mag_dir
            Hm = np.zeros((3, 15))
            Hm[:, 6:9] = _skew(up)
            s = math.sqrt(cfg.mag_sigma ** 2 / max(kf.n_mag, 1) + cfg.hard_iron ** 2) / self.mag_scale
            for j in range(3):
                rows.append((float(um[j] - up[j]), Hm[j], s))
        if kf.p is not None:
            hp = float(pressure_altitude(kf.p))
            if self.z0 is None:  # zeroing: the offset's mean against the filter's GPS-aided height
                self._z0_sum.append(hp - (self.frame.alt0 - self.p[2]))
                if kf.t - self.kfs[0].t < cfg.baro_zero_time:
                    return rows
                self.z0 = float(np.mean(self._z0_sum))
            Hb = np.zeros(15)
            Hb[2] = -1.0
            s = math.sqrt(cfg.baro_sigma ** 2 / max(kf.n_baro, 1) + cfg.baro_floor ** 2)
            rows.append((hp - (self.frame.alt0 - self.p[2] + self.z0), Hb, s))
        return rows

    # ------------------------------------------------------------ running

    def start(self):
        """The state at the first keyframe: attitude by TRIAD from gravity and the field, position and
        velocity from the first GPS fix, zero biases, the initial covariance p0."""
        kf0 = self.kfs[0]
        first, mag = start_fix(self.kfs, self.log.folder, "EKF")
        # gravity's direction from the mean specific force over the first second, less the acceleration the
        # GPS velocity shows (one sample in turbulence can tilt it by 10 deg)
        i1 = int(np.searchsorted(self.imu_t, self.imu_t[kf0.imu_index] + self.cfg.start_window))
        f_mean = self.imu_f[kf0.imu_index:max(i1, kf0.imu_index + 1)].mean(axis=0)
        fixes = [kf for kf in self.kfs if kf.gps is not None and kf.t <= kf0.t + self.cfg.start_window + 0.5]
        a_ned = ((fixes[-1].gps["vel"] - fixes[0].gps["vel"]) / (fixes[-1].t - fixes[0].t)
                 if len(fixes) > 1 and fixes[-1].t > fixes[0].t else np.zeros(3))
        # f = R^T (a - g): body "up" is -f; in NED the same vector is g - a
        self.R = triad(-f_mean, mag, (np.array([0.0, 0.0, G0]) - a_ned) / G0, self.mag_dir)
        self.p = first.gps["ned"] - first.gps["vel"] * (first.t - kf0.t)
        self.v = np.asarray(first.gps["vel"], dtype=float).copy()
        self.ba, self.bg = np.zeros(3), np.zeros(3)
        self.z0, self._z0_sum = None, []
        sp, sv, sa, sy, sba, sbg = self.cfg.p0
        self.P = np.diag([sp ** 2] * 3 + [sv ** 2] * 3 + [sa ** 2, sa ** 2, sy ** 2] + [sba ** 2] * 3 + [sbg ** 2] * 3)

    def run(self, progress=None) -> Estimate:
        t_wall = time.perf_counter()
        self.counters = {"keyframes": len(self.kfs), "gps_updates": 0}
        self.start()
        rows, lat = [], []
        every = max(1, len(self.kfs) // 100)
        for k, kf in enumerate(self.kfs):
            tic = time.perf_counter()
            if k > 0:
                self._propagate(self.kfs[k - 1].imu_index, kf.imu_index)
            self._update(self.measurement_rows(kf))
            if not (np.all(np.isfinite(self.P)) and np.all(np.isfinite(self.p))):
                raise FlightLogError(f"keyframe {k} (t = {kf.t:.2f} s): the EKF diverged (non-finite state)")
            rows.append(self._output(kf))
            lat.append(time.perf_counter() - tic)
            if progress is not None and k % every == 0:
                progress(k, len(self.kfs))
        arr = np.array(rows, dtype=float)
        cols = {c: np.full(len(arr), np.nan) for c in OUTPUT_COLUMNS}
        for i, c in enumerate(_EKF_COLUMNS):
            cols[c] = arr[:, i]
        self.counters["latency_p50_ms"] = float(np.percentile(lat, 50) * 1e3)
        self.counters["latency_p99_ms"] = float(np.percentile(lat, 99) * 1e3)
        self.counters["wall_seconds"] = time.perf_counter() - t_wall
        return Estimate(cols, dict(self.counters))

    def _output(self, kf):
        R = self.R
        roll = math.atan2(R[2, 1], R[2, 2])
        pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
        yaw = math.atan2(R[1, 0], R[0, 0])
        lat, lon, alt = self.frame.to_geodetic(self.p[0], self.p[1], self.p[2])
        return (kf.t, math.degrees(lat), math.degrees(lon), float(alt), *self.v, roll, pitch, yaw, *self.p,
                *self.ba, *self.bg, (self.z0 or 0.0))


_EKF_COLUMNS = ("t", "lat", "lon", "alt", "vn", "ve", "vd", "roll", "pitch", "yaw", "pn", "pe", "pd",
                "ba_x", "ba_y", "ba_z", "bg_x", "bg_y", "bg_z", "baro_bias")
