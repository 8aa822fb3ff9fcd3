"""airtwin file formats and protocols: the flight-log folder (the one interchange), autopilot logs
(PX4 ULog, ArduPilot DataFlash) converted into it, and X-Plane's UDP DATA packets."""
