"""``palpate compile [--all]``: compile the numba kernels into the cache ahead of time."""
from __future__ import annotations

import sys


def register(sub) -> None:
    comp = sub.add_parser("compile", help="precompile the numba kernels into numba's cache "
                          "(NUMBA_CACHE_DIR), e.g. for a lab machine or a container image")
    comp.add_argument("--all", action="store_true", help="also the fast kernel of every "
                      "preset, every estimator family and the dither change point (default: what "
                      "the presets' runs use, exact kernel)")
    comp.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    comp.set_defaults(func=run)


def run(args) -> int:
    from ...core.numba_fastpaths import compiling, status_line
    from ...simulation.deployment import precompile

    def log(line):
        sys.stderr.write(line + "\n")

    if not args.quiet:
        log(status_line())
    with compiling():  # palpate's compile scope (numba's fast paths)
        done = precompile(everything=args.all, log=None if args.quiet else log)
    if not args.quiet:
        print(f"compiled {len(done)} items in {sum(t for _, t in done):.1f} s")
    return 0
