"""Estimation of stiffness, damping and the Hunt-Crossley exponent (thesis chapter 4).

* :mod:`.recursive` -- the online estimators (RLS families, Kalman, NLMS, sliding window,
  Gauss-Newton; kernels: :mod:`palpate.core.estimation.recursive`): their registry, factory and
  pure-function twin; the classes by family in :mod:`.estimator` (the base),
  :mod:`.kelvin_voigt`, :mod:`.hunt_crossley` and :mod:`.regressions`, their options in
  :mod:`.options`;
* :mod:`.profile_ls` -- the profile least-squares Hunt-Crossley estimator
  (kernel: :mod:`palpate.core.estimation.profile_ls`);
* :mod:`.fitting` -- offline reference fits with :func:`scipy.optimize.least_squares`;
* :mod:`.conditions` -- validity conditions of the Hunt-Crossley estimators (§4.5).
"""
from __future__ import annotations

from .._lazy import lazy_exports

#: Public name -> the module that defines it (the names of :mod:`.recursive` before its split).
_ESTIMATORS = {"EstimatorTrace": "estimator", "Estimator": "estimator",
               "KelvinVoigtRLS": "kelvin_voigt", "HuntCrossleyDoubleStage": "hunt_crossley",
               "HuntCrossleyLog": "hunt_crossley", "KalmanRLS": "regressions",
               "NormalizedGradient": "regressions", "SlidingWindowLS": "regressions",
               "HuntCrossleyGaussNewton": "hunt_crossley",
               **dict.fromkeys(["ESTIMATORS", "make_estimator", "EstimatorState",
                                "initial_state", "step", "run"], "recursive")}
__all__ = [*_ESTIMATORS, "HuntCrossleyProfileLS", "FitResult", "fit_kelvin_voigt",
           "fit_hunt_crossley", "THRESHOLD_4_33"]

__getattr__, __dir__ = lazy_exports(__name__, {
    **_ESTIMATORS,
    "HuntCrossleyProfileLS": "profile_ls",
    **dict.fromkeys(["FitResult", "fit_kelvin_voigt", "fit_hunt_crossley"], "fitting"),
    "THRESHOLD_4_33": "conditions",
})
