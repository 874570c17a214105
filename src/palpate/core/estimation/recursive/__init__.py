"""numba kernels of the online estimators (thesis chapter 4, eqs 4.18-4.34, and beyond).

Everything here works on raw float64 arrays in SI units, laid out as :mod:`.layout` describes
(``state``, ``prm``, ``buf``, ``row``).  There are exactly two entry points, both
``@njit(cache=True, fastmath=False)`` and compiled once per method family by
:func:`kernels` (``update_one``/``update_block`` below pick it from ``prm``):

* :func:`update_one` -- one sample (what ``Estimator.update`` calls);
* :func:`update_block` -- a block of samples, writing theta after each sample and, optionally,
  the per-sample trace (what ``update_many`` and ``trace`` call).

Both run the same per-sample dispatcher :func:`.step.step`, so a block gives bit for
bit the result of the same samples fed one by one.  No exceptions are used for control flow: a
failed gate or a non-finite candidate update is rejected: theta is restored, P restarts from P0 and
the rejection is counted in ``state[S_NREJ]``.

Modules: :mod:`.layout` (slots), :mod:`.linalg` (RLS/Kalman updates, Cholesky),
:mod:`.forgetting` (4.22, 4.23), :mod:`.filters` (observer-matched regressors), one module
per method family (:mod:`.double_stage`, :mod:`.gauss_newton`, :mod:`.linear`),
:mod:`.common` (start, bounds, physical parameters) and :mod:`.step` (dispatch).
"""
from .common import (LNK_MAX, LNK_MIN, init_state, log_bounds, log_parameterised,
                     reset_covariance)
from .double_stage import listing_stage1, listing_stage2
from .forgetting import error_forgetting, exponential_forgetting
from .layout import *  # noqa: F401,F403  (the S_*, M_*, T_* slots)
from .step import *  # noqa: F401,F403  (method codes, physical, update_one, update_block)
