"""``palpate scenarios [--show NAME]``: list the presets, or print one as TOML."""
from __future__ import annotations


def register(sub) -> None:
    sc = sub.add_parser("scenarios", help="list the built-in presets, one line each")
    sc.add_argument("--show", metavar="NAME", help="print a preset (all keys) as TOML")
    sc.set_defaults(func=run)


def run(args) -> int:
    from ...scenario.schema import load_scenario, presets
    if args.show:
        print(load_scenario(args.show).to_toml(), end="")
        return 0
    items = presets()
    width = max(len(n) for n in items)
    for name, desc in items.items():
        print(f"{name:<{width}}  {desc}")
    return 0
