"""airtwin: trustworthy air data from IMU, GPS, magnetometer, barometer and a digital twin of the aircraft."""
__version__ = "0.1.0"
