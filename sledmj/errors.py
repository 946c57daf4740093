"""Typed errors raised by the library; only command-line front ends turn them into exit messages."""

from __future__ import annotations


class SledmjError(Exception):
    """Base class of every error sledmj raises on purpose."""


class RecordingError(SledmjError, ValueError):
    """A recording file is missing, malformed or inconsistent.

    The message always names the file and, where it applies, the column or row.
    """


class NoDataError(SledmjError, FileNotFoundError):
    """The published recordings could not be found or fetched."""


class ParameterError(SledmjError, ValueError):
    """A model parameter is unknown, out of bounds or inconsistent; the message names it."""


class SolutionFileError(SledmjError, ValueError):
    """A solution file (anchor .mat, result .json) is malformed; the message names the file."""


class IntegrationError(SledmjError, RuntimeError):
    """A simulation could not proceed (e.g. an event could not be located)."""


class UnsupportedError(SledmjError, ValueError):
    """An engine was asked for something it does not support (a mode, derivatives, ...).

    The message names the engine, what was asked and what the engine supports
    (its :class:`~sledmj.engines.base.Capabilities`).
    """


class ConfigError(SledmjError, FileNotFoundError):
    """A folder given by a flag or an environment variable does not exist; the message names it
    and where it came from (:mod:`sledmj.config`)."""
