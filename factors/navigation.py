"""Navigation rows and factors: NED barometer, GPS position with a height bias, magnetometer with a
hard-iron bias; GTSAM's own factors where they fit.

NED barometric row (pose, and the barometer's bias b: pressure altitude - altitude) [m]:

    e = (alt0 - t_d) + b - h(p_meas)      h: ISA pressure altitude (dynamics.atmosphere.pressure_altitude)

GPS antenna position with a height bias g (GPS height - height) [m], local NED frame, lever arm r (body):

    e = t + R r + (0, 0, -g) - z_ned      a GPS height g above the truth reads g less down

Magnetometer with the hard-iron bias h a state (body) [nT]:

    e = R^T m_ned + h - m_meas

GTSAM's BarometricFactor assumes z up, so its sign is wrong in NED; these rows are written for NED.
gtsam.GPSFactorArm is the GPS equation without the bias, and gtsam.MagPoseFactorPose3 takes the hard-iron
bias as a constant. GPS velocity: a PriorFactorVector on the velocity key; random walks of wind and
biases: BetweenFactorVector / CombinedImuFactor's bias model. The smoother stacks these rows in
factors.keyframe (its height biases are one Vector2, [barometer, GPS]; the standalone factors take each
bias as a double).
"""
from __future__ import annotations

import gtsam
import numpy as np

from airtwin.dynamics.atmosphere import pressure_altitude
from airtwin.factors.custom import checked_factor
from airtwin.factors.kinematics import skew


def baro_row(pose: gtsam.Pose3, bias: float, h_meas: float, alt0: float):
    """e (1,) [m] and its Jacobians wrt the pose (1x6) and the bias (1x1); h_meas: pressure altitude [m],
    alt0: altitude of the NED origin [m]."""
    R = pose.rotation().matrix()
    t = pose.translation()
    e = np.array([alt0 - t[2] + bias - h_meas])
    # the translation moves by R dp for a tangent step dp: d(t_d)/d dp = R[2, :]
    Jx = np.hstack([np.zeros((1, 3)), -R[2:3, :]])
    return e, Jx, np.ones((1, 1))


def baro_factor(kx: int, kz: int, p_meas: float, alt0: float, noise) -> gtsam.CustomFactor:
    """NED barometric factor from a static pressure p_meas [Pa]; alt0 [m]: altitude of the NED origin."""
    h = float(pressure_altitude(p_meas))

    def fn(values, jac):
        e, Jx, Jz = baro_row(values.atPose3(kx), values.atDouble(kz), h, alt0)
        return e, ([Jx, Jz] if jac else [])
    return checked_factor(noise, [kx, kz], [6, 1], fn)


def gps_row(pose: gtsam.Pose3, g: float, z_ned: np.ndarray, arm: np.ndarray):
    """e = t + R r + (0, 0, -g) - z_ned [m] (3,) and its Jacobians wrt the pose (3x6) and g (3,).

    A tangent step (dtheta, dp) moves t by R dp and R r by -R [r]x dtheta."""
    R = pose.rotation().matrix()
    Rr = R @ arm
    e = pose.translation() + Rr - z_ned
    e[2] -= g
    Jx = np.hstack([-R @ skew(arm), R])
    return e, Jx, np.array([0.0, 0.0, -1.0])


def gps_factor(kx: int, kz: int, z_ned, arm, noise) -> gtsam.CustomFactor:
    """GPS position factor with the height bias (a double key kz) [m]; z_ned: antenna position NED."""
    z_ned, arm = np.asarray(z_ned, dtype=float), np.asarray(arm, dtype=float)

    def fn(values, jac):
        e, Jx, Jg = gps_row(values.atPose3(kx), values.atDouble(kz), z_ned, arm)
        return e, ([Jx, Jg[:, None]] if jac else [])
    return checked_factor(noise, [kx, kz], [6, 1], fn)


def mag_row(R: np.ndarray, hard_iron: np.ndarray, m_meas: np.ndarray, m_ned: np.ndarray):
    """e = R^T m_ned + h - m_meas [nT] (3,) and its Jacobians wrt dtheta (3x3) and h (3x3).

    With the hard-iron bias h a state, the magnetometer no longer pins roll and pitch to a biased field."""
    u = R.T @ m_ned
    return u + hard_iron - m_meas, skew(u), np.eye(3)


def mag_factor(kx: int, km: int, m_meas, m_ned, scale: float, noise) -> gtsam.CustomFactor:
    """Magnetometer factor; the hard-iron key km holds h / scale (scale [nT]: the field's strength, as the
    smoother keeps it), m_meas and m_ned [nT]."""
    m_meas, m_ned = np.asarray(m_meas, dtype=float), np.asarray(m_ned, dtype=float)

    def fn(values, jac):
        e, Jt, Jh = mag_row(values.atPose3(kx).rotation().matrix(), scale * values.atVector(km), m_meas, m_ned)
        return e, ([np.hstack([Jt, np.zeros((3, 3))]), Jh * scale] if jac else [])
    return checked_factor(noise, [kx, km], [6, 3], fn)
