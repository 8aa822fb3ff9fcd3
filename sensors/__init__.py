"""airtwin instruments: the sensor and fault models of the simulator (the paper's channel chain, the
suite of instruments, the fault library). File formats and protocols are apart, in sensors.formats."""
