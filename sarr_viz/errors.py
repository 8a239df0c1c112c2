"""Typed errors: library code raises these; the CLI prints one line and exits 2."""

from __future__ import annotations

__all__ = ["SarrVizError", "InputError", "SymmetryError", "SarrVizWarning"]


class SarrVizError(Exception):
    """Base class for errors a user can fix (bad file, bad value)."""


class InputError(SarrVizError, ValueError):
    """A bad input file or value; the message names the file, line or value."""


class SymmetryError(SarrVizError, ValueError):
    """A kappa, class name or object id that cannot be resolved."""


class SarrVizWarning(UserWarning):
    """Something a user should know that does not stop the work (the CLI prints it as one line)."""
