"""Autopilot that flies the scenarios: attitude inner loops, altitude/climb, heading and airspeed outer loops.

It flies the truth (it is the simulator's pilot, not an estimator), in the sign conventions of
dynamics.aircraft. Loops, all gains in one place (AutopilotGains, SI units, rad):

  altitude reference h_ref' = clip(k_ref (h_target - h_ref), +-climb_rate), slewed at vs_accel (smooth)
  vertical speed    hdot_cmd = h_ref' + k_h (h_ref - h)
  pitch command     theta_c  = theta_trim + h_ref'/V + kp_vs e + I_vs - k_vp dz(V_c - V_f),  I_vs' = ki_vs e,
                    e = hdot_cmd - hdot, dz = dead zone of +-v_band (speed priority, as TECS)
  elevator          de = de_trim - k_theta (theta_c - theta) + k_q (q - q_turn)
  heading -> bank   phi_c = clip(k_psi wrap(psi_c - psi), +-bank_max), slewed at bank_rate
  aileron           da = -k_phi (phi_c - phi) + k_p p - I_phi,  I_phi' = ki_phi (phi_c - phi)
  rudder            dr = k_r (r - g sin(phi) cos(theta) / V) - k_beta beta     (yaw damper + coordination)
  throttle          dt = dt_trim + (m g h_ref'/V) / T(throttle=1) + kp_v (V_c - V_f) + I_v,  I_v' = ki_v (V_c - V_f)

Excitation inputs (doublet, 3-2-1-1) are added to one surface while that axis's loop is frozen at its
last command, so the response is the airframe's own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from airtwin.dynamics.aircraft import Aircraft
from airtwin.dynamics.earth import G0
from airtwin.dynamics.rotations import wrap_pi


@dataclass(frozen=True)
class AutopilotGains:
    k_theta: float = 1.2       # elevator per pitch error [rad/rad]
    k_q: float = 0.35          # elevator per pitch rate [rad/(rad/s)]
    k_ref: float = 0.15        # altitude reference capture [1/s]
    vs_accel: float = 0.5      # slew limit of the reference vertical speed [m/s^2] (smooth climb entry)
    k_h: float = 0.25          # vertical speed per altitude error [1/s]
    kp_vs: float = 0.012       # pitch per vertical-speed error [rad/(m/s)]
    ki_vs: float = 0.004       # [rad/m]
    i_vs_max: float = 0.2      # anti-windup limit [rad]
    k_psi: float = 1.0         # bank per heading error [rad/rad]
    bank_max: float = 0.436    # [rad] (25 deg)
    bank_rate: float = 0.17    # bank command slew [rad/s] (10 deg/s)
    k_phi: float = 0.6         # aileron per bank error [rad/rad]
    k_p: float = 0.08          # aileron per roll rate [rad/(rad/s)]
    ki_phi: float = 0.1        # [rad/(rad s)]
    k_r: float = 0.6           # rudder per yaw-rate error [rad/(rad/s)]
    k_beta: float = 0.5        # rudder per sideslip [rad/rad]
    kp_v: float = 0.05         # throttle per airspeed error [1/(m/s)]
    ki_v: float = 0.01         # [1/m]
    k_vp: float = 0.02         # speed protection: pitch down per m/s of speed deficit beyond v_band [rad/(m/s)]
    v_band: float = 2.0        # airspeed error tolerated before pitch trades altitude for speed [m/s]
    tau_v: float = 0.5         # airspeed filter time constant [s]
    default_climb_rate: float = 2.0  # vertical speed for altitude changes until a segment sets climb_rate [m/s]


@dataclass
class Targets:
    """What the flight plan asks for at a time; None means 'hold what you have'."""

    heading: float | None = None
    alt: float | None = None
    climb_rate: float | None = None
    tas: float | None = None
    bank: float | None = None
    excitation: tuple[str, float] | None = None  # (axis, additive command) while an excitation runs


class Autopilot:
    def __init__(self, aircraft: Aircraft, trim, gains: AutopilotGains = AutopilotGains(),
                 heading: float = 0.0, alt: float = 0.0):
        self.g = gains
        self.ac = aircraft
        self.trim = trim
        self.h_ref = alt
        self.href_dot = 0.0
        self.heading = heading
        self.alt_target = alt
        self.tas_target = trim.condition.tas
        self.climb_rate = gains.default_climb_rate
        self.phi_c = 0.0
        self.i_vs = 0.0
        self.i_phi = 0.0
        self.i_v = 0.0
        self.v_f = trim.condition.tas
        self.frozen: dict[str, float] = {}
        self.last = (trim.elevator, trim.aileron, trim.rudder, trim.throttle)

    def set_targets(self, tg: Targets) -> None:
        if tg.heading is not None:
            self.heading = tg.heading
        if tg.alt is not None:
            self.alt_target = tg.alt
        if tg.climb_rate is not None:
            self.climb_rate = tg.climb_rate
        if tg.tas is not None:
            self.tas_target = tg.tas

    def command(self, dt: float, roll: float, pitch: float, yaw: float, p: float, q: float, r: float,
                alt: float, hdot: float, tas: float, beta: float, rho: float,
                bank: float | None = None, excitation: tuple[str, float] | None = None):
        """Surface and throttle commands (de, da, dr, throttle) for one control step of dt [s]."""
        g, tr = self.g, self.trim
        V = max(tas, 1.0)
        # altitude reference and vertical speed loop
        want = max(-self.climb_rate, min(self.climb_rate, g.k_ref * (self.alt_target - self.h_ref)))
        step = g.vs_accel * dt
        href_dot = self.href_dot = self.href_dot + max(-step, min(step, want - self.href_dot))
        self.h_ref += href_dot * dt
        e_vs = href_dot + g.k_h * (self.h_ref - alt) - hdot
        # speed protection (speed priority, as TECS): beyond v_band, pitch trades height for airspeed
        e_v = self.tas_target - self.v_f
        excess = e_v - max(-g.v_band, min(g.v_band, e_v))
        theta_c = tr.theta + href_dot / V + g.kp_vs * e_vs + self.i_vs - g.k_vp * excess
        # heading -> bank, slewed
        if bank is None:
            phi_t = max(-g.bank_max, min(g.bank_max, g.k_psi * wrap_pi(self.heading - yaw)))
        else:
            phi_t = bank
        step = g.bank_rate * dt
        self.phi_c += max(-step, min(step, phi_t - self.phi_c))
        e_phi = self.phi_c - roll
        q_turn = G0 / V * math.sin(roll) ** 2 / max(math.cos(roll), 0.2)
        r_turn = G0 / V * math.sin(roll) * math.cos(pitch)
        de = tr.elevator - g.k_theta * (theta_c - pitch) + g.k_q * (q - q_turn)
        da = tr.aileron - g.k_phi * e_phi + g.k_p * p - self.i_phi
        dr = tr.rudder + g.k_r * (r - r_turn) - g.k_beta * beta
        # airspeed by throttle, with the climb power as feed-forward
        self.v_f += (tas - self.v_f) * min(1.0, dt / g.tau_v)
        full = self.ac.propulsion.thrust(1.0, V, rho)  # thrust per unit throttle [N]
        ff = self.ac.mass.mass * G0 * href_dot / V / max(full, 1e-3)
        thr = tr.throttle + ff + g.kp_v * e_v + self.i_v
        cmd = [de, da, dr, thr]
        # excitation: freeze the axis at its last command and add the input
        axes = ("elevator", "aileron", "rudder", "throttle")
        if excitation is not None:
            axis, value = excitation
            i = axes.index(axis)
            base = self.frozen.setdefault(axis, self.last[i])
            cmd[i] = base + value
        else:
            self.frozen.clear()
        # integrators with anti-windup: clamped; held while their axis is frozen, the airspeed one also
        # while the throttle saturates
        cs = self.ac.controls
        if "elevator" not in self.frozen:
            self.i_vs = max(-g.i_vs_max, min(g.i_vs_max, self.i_vs + g.ki_vs * e_vs * dt))
        if "aileron" not in self.frozen:
            self.i_phi = max(-0.1, min(0.1, self.i_phi + g.ki_phi * e_phi * dt))
        if cs.throttle.min < thr < cs.throttle.max and "throttle" not in self.frozen:
            self.i_v = max(-0.5, min(0.5, self.i_v + g.ki_v * e_v * dt))
        if excitation is None:
            self.last = tuple(cmd)
        return cmd
