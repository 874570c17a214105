"""``python -m palpate``: the command line."""
from .cli import run

run()
