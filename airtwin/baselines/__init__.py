"""Baselines airtwin is measured against: the source paper's navigation EKF, the PX4-style and
ArduPilot-style airspeed checks, and synthetic airspeeds (groundspeed minus wind, trim tables)."""
