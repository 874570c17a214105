"""``python -m palpate``: the command line."""
from .cli.entry import run

run()
