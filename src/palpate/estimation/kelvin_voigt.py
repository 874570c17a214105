"""The Kelvin-Voigt estimator: single-stage RLS on F = K δ + D δ̇ (4.24, 4.26)."""
from __future__ import annotations

from ..core import codes
from ..core.estimation import recursive as rls
from .estimator import Estimator
from .options import COMMON_OPTIONS, RECORDING_DEFAULTS, RLS_OPTIONS

__all__ = ["KelvinVoigtRLS"]


class KelvinVoigtRLS(Estimator):
    """Single-stage RLS for Kelvin-Voigt, F = K δ + D δ̇ (4.24, 4.26).

    θ = [K, D] (N/m, N s/m), ψ = [δ, δ̇], y = f.  Gate (default, as the listing): δ > 0, f > 0.

    Options (keywords; defaults in brackets): ``forgetting`` ["error-dependent"] |
    "constant" | "exponential"; ``forgetting_factor`` [0.99]; ``alpha1..3`` [0.05, 500, 2]
    (4.23); ``exponential_alpha`` [0.05], ``exponential_rate`` [1 1/s] (4.22);
    ``initial_stiffness`` [1e3]; ``initial_damping`` [1e2]; ``initial_covariance`` [100];
    ``anti_windup`` ["trace"] | "none" | "directional"; ``max_trace`` [trace P0];
    ``min_penetration`` [0 m]; ``min_force`` [0 N]; ``sample_time`` [1e-4 s];
    ``observer_cutoff`` [None rad/s]; ``observer_discretization`` ["euler-delayed"] | "euler" |
    "exact"; ``covariance_reset`` ["none"] | "contact-onset"; ``reset_gap`` [100 samples].
    """

    method = "kelvin-voigt"
    _code = rls.KV
    _defaults = {**RLS_OPTIONS, **COMMON_OPTIONS, **RECORDING_DEFAULTS,
                 "initial_covariance": 1e12}

    def _configure(self, opts, prm):
        prm[rls.M_MODEL] = codes.REG_KV
        return 2, [float(opts["initial_stiffness"]), float(opts["initial_damping"])]
