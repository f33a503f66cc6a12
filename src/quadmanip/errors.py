"""The project's own exceptions and warnings.

Everything a user can get wrong raises a subclass of :class:`QuadmanipInputError`, whose
message is one line naming the field and the fix; the command line turns it into exit 2.
"""

from __future__ import annotations


class QuadmanipInputError(ValueError):
    """Bad input from a user: a scenario, a spec or a command-line argument."""


class ModelError(QuadmanipInputError):
    """A robot spec that no rigid-body system can have."""


class PhysicalConsistencyWarning(UserWarning):
    """A parameter kept for reproducing the paper although no real robot has it."""


class TheoremConditionWarning(UserWarning):
    """Gains that break a stability theorem's conditions (the run still goes ahead)."""
