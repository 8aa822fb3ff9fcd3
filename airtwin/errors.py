"""airtwin's exceptions: one base, AirtwinError, that the command line catches and reports in one line.

    AirtwinError
      ConfigError        a configuration file or option: names the file and the dotted field
      FlightLogError     a flight-log folder or an autopilot log: names the file, row and column
      PacketError        a malformed X-Plane DATA packet (its reason is counted)
      SimulationError    the simulator cannot fly the scenario (departure, untrimmable start)
        JSBSimError      JSBSim cannot load or fly the model
      TrimError          no trim at the asked condition
      EstimatorError     the estimator cannot go on (the message says where and why)
      IdentifyError      the data cannot give a fit (too few keyframes, no air data, no controls)

Each also derives from the builtin its callers caught before (ValueError or RuntimeError), so that
`except ValueError` keeps working. Every layer may import this module: it imports nothing of airtwin.
"""


class AirtwinError(Exception):
    """An input or condition airtwin refuses, with a message that says which and why."""


class ConfigError(AirtwinError, ValueError):
    """A configuration problem, located by file and field."""

    def __init__(self, source: str, field: str, message: str):
        self.source, self.field = str(source), field
        super().__init__(f"{source}: {field}: {message}" if field else f"{source}: {message}")


class FieldValueError(AirtwinError, ValueError):
    """A dataclass field's value outside its range, raised by the dataclass's own checks; the loader
    (dynamics.config.build) locates it in its file as a ConfigError."""

    def __init__(self, field: str, message: str):
        self.field, self.message = field, message
        super().__init__(f"{field}: {message}")


class FlightLogError(AirtwinError, ValueError):
    """A problem with a flight-log folder; the message names the file, and the row and column if any."""


class PacketError(AirtwinError, ValueError):
    """A DATA packet that cannot be read; `reason` is the counter it goes to."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


class SimulationError(AirtwinError, RuntimeError):
    """The simulator cannot fly the scenario."""


class JSBSimError(SimulationError):
    """JSBSim cannot load or fly the model."""


class TrimError(AirtwinError, ValueError):
    """No trim at the asked condition."""


class EstimatorError(AirtwinError, RuntimeError):
    """The estimator cannot go on (the message says where and why)."""


class IdentifyError(AirtwinError, ValueError):
    """Data that cannot give a fit (too few keyframes, no air data, no controls)."""
