"""airtwin GTSAM factors (IMU, GPS, magnetometer, barometer, air data, digital twin). Not yet built: issue 4."""
