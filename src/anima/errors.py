"""The one error type for bad input files, shared by every reader in anima."""

from __future__ import annotations

from pathlib import Path


class MalformedFileError(ValueError):
    """A data file could not be read. Carries the file and, where known, the 1-based line number.

    ``str(err)`` is one line, ``"<path>:<line>: <reason>"``, so the CLI can print it as is.
    """

    def __init__(self, path: str | Path, reason: str, line: int | None = None):
        self.path = Path(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {reason}")


class ConfigError(ValueError):
    """An invalid configuration, detected before any work starts."""


class CheckpointError(RuntimeError):
    """A checkpoint file is missing, truncated or corrupt."""
