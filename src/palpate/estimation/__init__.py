"""Estimation of stiffness, damping and the Hunt-Crossley exponent (thesis chapter 4).

* :mod:`.recursive` -- the online estimators (RLS families, Kalman, NLMS, sliding window,
  Gauss-Newton; kernels: :mod:`palpate.core.estimation.recursive`);
* :mod:`.profile_ls` -- the profile least-squares Hunt-Crossley estimator
  (kernel: :mod:`palpate.core.estimation.profile_ls`);
* :mod:`.fitting` -- offline reference fits with :func:`scipy.optimize.least_squares`;
* :mod:`.conditions` -- validity conditions of the Hunt-Crossley estimators (§4.5).
"""
from __future__ import annotations

from .._lazy import lazy_exports

_RECURSIVE = ["EstimatorTrace", "Estimator", "KelvinVoigtRLS", "HuntCrossleyDoubleStage",
              "HuntCrossleyLog", "KalmanRLS", "NormalizedGradient", "SlidingWindowLS",
              "HuntCrossleyGaussNewton", "ESTIMATORS", "make_estimator", "EstimatorState",
              "initial_state", "step", "run"]
__all__ = [*_RECURSIVE, "HuntCrossleyProfileLS", "FitResult", "fit_kelvin_voigt",
           "fit_hunt_crossley", "THRESHOLD_4_33"]

__getattr__, __dir__ = lazy_exports(__name__, {
    **dict.fromkeys(_RECURSIVE, "recursive"),
    "HuntCrossleyProfileLS": "profile_ls",
    **dict.fromkeys(["FitResult", "fit_kelvin_voigt", "fit_hunt_crossley"], "fitting"),
    "THRESHOLD_4_33": "conditions",
})
