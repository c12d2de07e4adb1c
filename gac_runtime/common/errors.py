"""The project's errors: one base, ``GacError``, and a typed subclass per kind of thing that can be wrong.

The CLI turns any ``GacError`` into one line naming what was wrong (exit 2; 3 for a fault of the running
system, ``exit_code``); any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations


class GacError(Exception):
    """Something a user, a file, a packet or a link got wrong: reported as one line, never a traceback."""

    exit_code = 2


class ConfigError(GacError):
    """A configuration file (or a flag standing for one of its keys) is unreadable or breaks its schema."""

    def __init__(self, file, key: str, message: str):
        self.file = str(file)
        self.key = key
        self.message = message
        named = key and self.file != f"--set {key}"  # a flag that names the key already: not twice
        super().__init__(f"{self.file}: {key}: {message}" if named else f"{self.file}: {message}")

    def __reduce__(self):  # survives a process boundary (a worker's error reaches the parent whole)
        return type(self), (self.file, self.key, self.message)


class ConfigValueError(GacError):
    """Raised by a schema's ``__post_init__`` for a value of the right type that is not acceptable."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self):
        return type(self), (self.field, self.message)


class ProtocolError(GacError):
    """A datagram that is not a valid packet of its protocol."""


class RobotError(GacError):
    """The robot link failed: not connected, no answer, or the robot refused."""

    exit_code = 3


class PreflightError(RobotError):
    """The controller is not fit to start: in error, e-stopped, teach pendant enabled, wrong version or cycle."""


class PolicyError(GacError):
    """A checkpoint that cannot be read, or cannot be used with this runtime configuration."""


class DatasetError(GacError):
    """A file that is not a recording, or a dataset that cannot be read."""


class IKError(GacError):
    """Inverse kinematics found no configuration within tolerance and joint limits (a pose out of reach)."""


class ModelError(GacError):
    """An unknown robot model, or a model file that does not match its description."""


class UsageError(GacError):
    """A command-line value that no config key stands for (e.g. a malformed --sweep), refused before any work."""
