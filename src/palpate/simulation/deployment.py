"""Deployment: every kernel the presets use, compiled into numba's cache ahead of time.

``palpate compile`` runs :func:`precompile` (for a lab machine or a container image, so that
no run there compiles).  It sits apart from :mod:`.compilation` because it drives whole runs
(:func:`palpate.simulation.simulate`), which themselves use :mod:`.compilation`.
"""
from __future__ import annotations

import time

__all__ = ["precompile"]


def precompile(everything: bool = False, log=None) -> list[tuple[str, float]]:
    """Compile into numba's cache what the presets' runs use.

    Runs every preset once (so exactly the kernels its run calls get compiled, or loaded when
    already cached) with the exact kernel; with ``everything``, also with the fast kernel,
    every estimator family's kernels and the dither detector's change point.

    Parameters
    ----------
    everything : bool
        Also the fast kernel of every preset, every estimator family and the dither
        detector's change point.
    log : callable, optional
        Called with a line of text per item done (e.g. ``print``).

    Returns
    -------
    list of (item, seconds)
    """
    import numpy as np

    from ..core import codes
    from ..core.estimation import recursive as rls
    from ..scenario.schema import presets
    from .closed_loop import simulate
    from .compilation import signature_of

    done = []

    def note(item, t0):
        dt = time.perf_counter() - t0
        done.append((item, dt))
        if log is not None:
            log(f"{item}: {dt:.1f} s")

    kernels = ("exact", "fast") if everything else ("exact",)
    for name in presets():
        for kernel in kernels:
            t0 = time.perf_counter()
            simulate(name, progress=False, simulation__kernel=kernel)
            note(f"{name} ({kernel} kernel)", t0)
    if everything:
        for code, family in enumerate(codes.ESTIMATOR_KERNELS):
            t0 = time.perf_counter()
            k = rls.kernels(code)
            state = np.zeros(rls.STATE_SIZE)
            prm = np.zeros(rls.PARAM_SIZE)
            buf = np.zeros((1, 4))
            row = np.zeros(rls.TRACE_COLS)
            x = np.zeros(1)
            # the signatures the estimators call them with (compiled, not run)
            k.update_one.compile(signature_of((state, prm, buf, 0.0, 0.0, 0.0, row)))
            k.update_block.compile(signature_of(
                (state, prm, buf, x, x, x, np.empty((1, 3)), np.empty((1, rls.TRACE_COLS)),
                 False, row)))
            note(f"estimator family {family}", t0)
        # the dither detector's own onset refinement (a standalone detector's events; in a
        # run only where force_onset finds no onset)
        from ..core.detection.change_point import hinge_change_point
        t0 = time.perf_counter()
        hinge_change_point.compile(signature_of((np.zeros(4), 0, 1, 0.0, True)))
        note("dither contact change point", t0)
    return done
