"""The error of the haptic database (:mod:`palpate.database`)."""
from __future__ import annotations

from ..errors import PalpateInputError

__all__ = ["DatabaseError"]


class DatabaseError(PalpateInputError):
    """The database cannot be used: not a database, corrupted, newer schema, unknown entry."""
