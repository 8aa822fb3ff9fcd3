"""airtwin instruments: sensor and fault models, and the flight-log folder format (read, validate, write)."""
