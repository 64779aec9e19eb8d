"""One exception root for everything outlinebake raises on purpose.

Each error names the input it is about and, where there is one, the way out.
The CLI turns them into one line and exit code 2; library users can catch
:class:`OutlinebakeError` (or the built-in each subclasses).
"""

from __future__ import annotations


class OutlinebakeError(Exception):
    """Root of all deliberate outlinebake errors."""


class InputError(OutlinebakeError, ValueError):
    """Input data that violates the mesh contract (shape, dtype, NaN, indices)."""


class ReadError(OutlinebakeError, OSError):
    """A file could not be read: missing, truncated, corrupt, unsafe, wrong format."""

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")

    def __str__(self) -> str:  # OSError.__str__ would add errno noise
        return f"{self.path}: {self.reason}"


class UnknownFormatError(ReadError):
    """No reader or writer is registered for a file's suffix."""


class WriteError(OutlinebakeError, OSError):
    """A file could not be written (nothing half-written is left behind)."""

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")

    def __str__(self) -> str:
        return f"{self.path}: {self.reason}"


class ConfigError(OutlinebakeError, ValueError):
    """A configuration file or option is invalid (unknown key, bad value)."""


class RepairError(OutlinebakeError, RuntimeError):
    """A mesh could not be repaired within the limits asked for."""


class MissingDependencyError(OutlinebakeError, ImportError):
    """An optional dependency is not installed; the message names the extra."""
