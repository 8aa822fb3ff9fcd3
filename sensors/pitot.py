"""Pitot probes and the pneumatics behind them.

Impact pressure of a Pitot probe below Mach 1 (compressible, isentropic):

    qc = p [(1 + (gamma - 1)/2 M^2)^(gamma/(gamma - 1)) - 1] = p [(1 + 0.2 M^2)^3.5 - 1]     [Pa]

and back: M = sqrt(5 [((qc/p) + 1)^(2/7) - 1]), TAS = M sqrt(gamma R T). The probe senses the flow at its
lever arm, v = v_r + omega x r. Each probe's differential transducer reads qc = p_total_line -
p_static_line: faults act on these lines (pneumatic faults) or on the transducer output (signal faults).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from airtwin.dynamics.atmosphere import GAMMA_AIR, R_AIR
from airtwin.sensors.channel import ChannelConfig


def impact_pressure(p: np.ndarray, mach: np.ndarray) -> np.ndarray:
    """qc [Pa] from static pressure p [Pa] and Mach number (subsonic)."""
    return p * ((1.0 + 0.2 * np.asarray(mach) ** 2) ** 3.5 - 1.0)


def mach_from_qc(qc: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Mach number from impact and static pressure [Pa]; qc <= 0 gives 0."""
    ratio = np.maximum(np.asarray(qc, dtype=float), 0.0) / np.asarray(p, dtype=float)
    return np.sqrt(5.0 * ((ratio + 1.0) ** (2.0 / 7.0) - 1.0))


def tas_from_qc(qc, p, T) -> np.ndarray:
    """True airspeed [m/s] from qc [Pa], static pressure [Pa] and static air temperature [K]."""
    return mach_from_qc(qc, p) * np.sqrt(GAMMA_AIR * R_AIR * np.asarray(T))


P0 = 101325.0                       # sea-level ISA pressure [Pa]
A0 = 340.294                        # sea-level ISA speed of sound [m/s]


def calibrated_airspeed(qc) -> np.ndarray:
    """CAS [m/s] from impact pressure [Pa]: the airspeed at which sea-level air gives this qc,
    CAS = a0 sqrt(5 [((qc/p0) + 1)^(2/7) - 1]) (an airspeed indicator's reading)."""
    return A0 * mach_from_qc(qc, P0)


def impact_pressure_from_cas(cas) -> np.ndarray:
    """qc [Pa] from CAS [m/s]: p0 [(1 + 0.2 (CAS/a0)^2)^3.5 - 1]."""
    return impact_pressure(P0, np.asarray(cas, dtype=float) / A0)


def static_temperature_from_tat(tat, mach, recovery: float = 1.0):
    """T = TAT / (1 + r 0.2 M^2) [K]."""
    return np.asarray(tat) / (1.0 + recovery * 0.2 * np.asarray(mach) ** 2)


def _pitot_default():
    return ChannelConfig(noise_std=10.0, sample_time=0.02)


@dataclass(frozen=True)
class PitotConfig:
    count: int = 1                                                   # redundant probes: qc_1 .. qc_n
    channel: ChannelConfig = field(default_factory=_pitot_default)   # transducer, Pa
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)          # probe position from the CG [m]

    def __post_init__(self):
        if not 1 <= self.count <= 8:
            raise ValueError("count must be 1..8")
        self.channel.check_axes(1, "channel")


def probe_airspeed(truth: dict, r) -> np.ndarray:
    """|v_r + omega x r| [m/s]: the airspeed the probe sees at lever arm r (body)."""
    V, a, b = truth["tas"], truth["alpha"], truth["beta"]
    v = np.column_stack([V * np.cos(a) * np.cos(b), V * np.sin(b), V * np.sin(a) * np.cos(b)])
    w = np.column_stack([truth["p"], truth["q"], truth["r"]])
    return np.linalg.norm(v + np.cross(w, np.asarray(r, dtype=float)), axis=1)


def true_impact_pressure(truth: dict, r) -> np.ndarray:
    """qc [Pa] at the probe from the truth (static pressure, temperature, probe airspeed)."""
    a = np.sqrt(GAMMA_AIR * R_AIR * truth["temperature"])
    return impact_pressure(truth["p_static"], probe_airspeed(truth, r) / a)
