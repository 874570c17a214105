"""The version of palpate (read by ``palpate --version``, the database and the report)."""

__version__ = "0.1.0"
