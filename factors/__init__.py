"""airtwin GTSAM factors: air-relative kinematics, Pitot and vane factors, digital-twin force and moment
factors, NED barometer, and the wrappers that make Python factors safe (factors.custom)."""
