"""Exceptions raised by spallkit.

Every exception a user can cause derives from :class:`SpallkitError`; the CLI prints
its message on one line and exits with code 2. Anything else is a bug.
"""

from __future__ import annotations


class SpallkitError(Exception):
    """A problem with the user's input or with the physics of the requested case."""


class CaseFileError(SpallkitError, ValueError):
    """A case file is missing, unreadable or invalid."""


class NoEquilibriumError(SpallkitError):
    """The quasi-static load distribution (Eq. 15) has no solution."""


class SimulationError(SpallkitError):
    """The time integration of Eq. 9 failed (step-size underflow, non-finite state)."""


class SignalError(SpallkitError, ValueError):
    """A recording is unreadable or unfit for analysis."""


class CalibrationError(SpallkitError, ValueError):
    """The records or the calibration settings cannot give a calibration."""
