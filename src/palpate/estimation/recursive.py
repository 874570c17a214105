"""Streaming estimators of environment stiffness, damping and Hunt-Crossley exponent.

Every estimator takes one sample at a time, or a block, of

* ``x`` -- penetration δ (m), measured from the contact position,
* ``v`` -- its rate δ̇ (m/s),
* ``f`` -- the contact force (N, ≥ 0), e.g. the reaction force observer output,

and offers ``update(x, v, f) -> theta``, ``update_many(x, v, f) -> (N, p) array``,
``trace(x, v, f) -> EstimatorTrace``, ``reset()``, ``reset_covariance()`` and the attributes
``theta``, ``P``, ``beta``, ``parameters`` (dict ``stiffness``/``damping``/``exponent``) and
``std`` (their standard deviations from P and the residual variance).  The numerics live in
:mod:`palpate.core.estimation.recursive` (one numba kernel call per ``update``, ``update_many`` or
``trace``).

Methods (registry :data:`ESTIMATORS`, factory :func:`make_estimator`):

* ``"kelvin-voigt"`` -- :class:`KelvinVoigtRLS` (4.24, 4.26);
* ``"double-stage"`` -- :class:`HuntCrossleyDoubleStage` (4.27-4.29, Appendix A);
* ``"log"`` -- :class:`HuntCrossleyLog` (4.30-4.34);
* ``"kalman"`` -- :class:`KalmanRLS` (random-walk parameters);
* ``"nlms"`` -- :class:`NormalizedGradient` (normalised LMS);
* ``"sliding-window"`` -- :class:`SlidingWindowLS` (exact least squares on the last N samples);
* ``"gauss-newton"`` / ``"unbiased"`` -- :class:`HuntCrossleyGaussNewton` (nonlinear, unbiased).

A pure-function twin of every class is :func:`initial_state` / :func:`step` / :func:`run`.

The classes live by family -- :mod:`.estimator` (the base :class:`Estimator` and
:class:`EstimatorTrace`), :mod:`.kelvin_voigt`, :mod:`.hunt_crossley`, :mod:`.regressions` --
and their options in :mod:`.options`; this module holds the registry, the factory and the
pure-function twin, and answers for all of their names.
"""
from __future__ import annotations

# names of this module before the split that it keeps (hence F401 is silenced)
import math  # noqa: F401
from dataclasses import dataclass, field  # noqa: F401
from typing import Any, NamedTuple  # noqa: F401

import numpy as np

from ..core import codes  # noqa: F401
from ..core.estimation import recursive as rls
from .estimator import Estimator, EstimatorTrace, as_block, as_scalar
from .hunt_crossley import HuntCrossleyDoubleStage, HuntCrossleyGaussNewton, HuntCrossleyLog
from .kelvin_voigt import KelvinVoigtRLS
from .options import MAX_INITIAL_COVARIANCE, MAX_WINDOW  # noqa: F401
from .regressions import KalmanRLS, NormalizedGradient, SlidingWindowLS

__all__ = [
    "EstimatorTrace", "Estimator", "KelvinVoigtRLS", "HuntCrossleyDoubleStage", "HuntCrossleyLog",
    "KalmanRLS", "NormalizedGradient", "SlidingWindowLS", "HuntCrossleyGaussNewton",
    "ESTIMATORS", "make_estimator", "EstimatorState", "initial_state", "step", "run",
]


ESTIMATORS: dict[str, type] = {
    "kelvin-voigt": KelvinVoigtRLS,
    "double-stage": HuntCrossleyDoubleStage,
    "log": HuntCrossleyLog,
    "kalman": KalmanRLS,
    "nlms": NormalizedGradient,
    "sliding-window": SlidingWindowLS,
    "gauss-newton": HuntCrossleyGaussNewton,
    "unbiased": HuntCrossleyGaussNewton,
}


def make_estimator(method: str, **options) -> Estimator:
    """Build an estimator by registry name.

    Parameters
    ----------
    method : str
        One of :data:`ESTIMATORS` ("kelvin-voigt", "double-stage", "log", "kalman", "nlms",
        "sliding-window", "gauss-newton" / "unbiased").
    **options
        Constructor options of the class; each must be one the class takes
        (``ESTIMATORS[method]._defaults``).  A scenario's ``estimator.*`` keys reach an
        estimator through :func:`palpate.scenario.options.estimator_from_scenario`.

    Raises
    ------
    ValueError
        Naming the unknown method or option and the allowed values.
    """
    if method not in ESTIMATORS:
        raise ValueError(f"unknown estimator method {method!r}; allowed: " + ", ".join(ESTIMATORS))
    return ESTIMATORS[method](**options)


# -- pure-function twin ------------------------------------------------------------------------
class EstimatorState(NamedTuple):
    """Immutable-by-convention state of the functional API (arrays are never mutated).

    Attributes
    ----------
    method : str
        Registry name of the estimator (:data:`ESTIMATORS`).
    prm : ndarray
        Its kernel parameters (:mod:`palpate.core.estimation.recursive` layout ``M_*``).
    state : ndarray
        Its kernel state (layout ``S_*``): θ first, then P, β, the filters' states, ...
    buf : ndarray, shape (window or 1, 4)
        The sliding window's ring buffer (one unused row for the other methods).
    p : int
        Number of internal parameters (length of θ).
    """

    method: str
    prm: np.ndarray
    state: np.ndarray
    buf: np.ndarray
    p: int


def initial_state(method: str, **options) -> EstimatorState:
    """Initial :class:`EstimatorState` of ``make_estimator(method, **options)``.

    Parameters
    ----------
    method : str
        Registry name (:data:`ESTIMATORS`), as :func:`make_estimator`.
    **options
        Constructor options of that estimator class.

    Returns
    -------
    EstimatorState
    """
    e = make_estimator(method, **options)
    return EstimatorState(method, e._prm.copy(), e._state.copy(), e._buf.copy(), e._p)


def step(s: EstimatorState, x: float, v: float, f: float) -> tuple[EstimatorState, np.ndarray]:
    """Pure one-sample update: returns ``(new_state, theta)``; ``s`` is left untouched.

    Parameters
    ----------
    s : EstimatorState
        The state before the sample (from :func:`initial_state` or a previous step).
    x : float
        Penetration δ (m).
    v : float
        Penetration rate δ̇ (m/s).
    f : float
        Contact force (N).

    Returns
    -------
    new_state : EstimatorState
        The state after the sample (new ``state`` and ``buf`` arrays).
    theta : ndarray, shape (p,)
        The internal parameter vector θ after the sample.
    """
    st = s.state.copy()
    buf = s.buf.copy()
    rls.kernels(int(s.prm[rls.M_METHOD])).update_one(st, s.prm, buf, as_scalar("x", x),
                                                     as_scalar("v", v), as_scalar("f", f),
                                                     np.zeros(rls.TRACE_COLS))
    return s._replace(state=st, buf=buf), st[:s.p].copy()


def run(method: str, x, v, f, **options) -> np.ndarray:
    """Pure block run from the initial state: theta after each sample, shape (N, p).

    Parameters
    ----------
    method : str
        Registry name (:data:`ESTIMATORS`), as :func:`make_estimator`.
    x : array_like, shape (N,)
        Penetration δ (m).
    v : array_like, shape (N,)
        Penetration rate δ̇ (m/s).
    f : array_like, shape (N,)
        Contact force (N).
    **options
        Constructor options of that estimator class.

    Returns
    -------
    ndarray, shape (N, p)
        The internal parameter vector θ after each sample.
    """
    s = initial_state(method, **options)
    x, v, f = as_block(x, v, f)
    th = np.empty((x.size, s.p))
    rls.kernels(int(s.prm[rls.M_METHOD])).update_block(
        s.state, s.prm, s.buf, x, v, f, th, np.empty((1, rls.TRACE_COLS)), False,
        np.zeros(rls.TRACE_COLS))
    return th
