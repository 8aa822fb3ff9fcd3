"""airtwin truth side: atmosphere, wind, aircraft model, 6-DOF equations of motion, trim, autopilot."""
