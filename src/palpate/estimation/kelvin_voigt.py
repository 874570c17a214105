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

    The no-argument defaults are those of a recording of unknown material (constant β = 1,
    an uninformative P0 = 1e12); the listing's closed-loop tuning (error-dependent forgetting,
    P0 = 100) is set by the presets.

    Parameters
    ----------
    **options
        Keyword options, listed below with their defaults; any other keyword is a
        ValueError.

    Other Parameters
    ----------------
    forgetting : {"constant", "exponential", "error-dependent"}, default "constant"
        Forgetting law: constant ``forgetting_factor``, exponential (4.22) or
        error-dependent (4.23).
    forgetting_factor : float, default 1.0
        β of the constant law and β0 of the error-dependent one, in (0, 1] [-].
    alpha1, alpha2, alpha3 : float, default 0.05, 500.0, 2.0
        α1 [-, in [0, 1)], α2 [1/N] and α3 [N] of the error-dependent law (4.23),
        ``β = 1 - α1 (1/2 + atan(α2 (|e| - α3)) / π)`` from the last force error e [N].
    exponential_alpha : float, default 0.05
        α of the exponential law (4.22), ``β = 1 - α exp(-μ t)``, in [0, 1) [-].
    exponential_rate : float, default 1.0
        μ of the exponential law (4.22) [1/s].
    anti_windup : {"none", "trace", "directional"}, default "trace"
        "trace": no forgetting while trace(P) is at ``max_trace`` (and P scaled back onto
        it); "directional": the same, and only the excited direction is forgotten.
    max_trace : float, optional
        Bound of trace(P) for the anti-windup; default (None): the trace of the initial
        covariance.
    initial_stiffness : float, default 1e3
        K0 [N/m].
    initial_damping : float, default 1e2
        D0 [N s/m].
    initial_covariance : float or sequence of float, default 1e12
        P0, a scalar or one value per parameter, positive and at most 1e100 (units of
        θ²: (N/m)², (N s/m)²).
    min_penetration : float, default 0.0
        Gate: updates only where δ > ``min_penetration`` [m].
    min_force : float, default 0.0
        Gate: updates only where f > ``min_force`` [N].
    sample_time : float, default 1e-4
        Sample time T [s] (of the observer-matched filter and the exponential law's time).
    observer_cutoff : float, optional
        Cutoff Gobs [rad/s] of the force observer, whose low-pass is then applied to the
        regressors (observer-matched filtering); default None: off.
    observer_discretization : {"euler-delayed", "euler", "exact"}, default "euler-delayed"
        Discretisation of that low-pass; the Euler ones need ``observer_cutoff * T < 1``.
    covariance_reset : {"none", "contact-onset"}, default "none"
        "contact-onset": P is reset to P0 at the first gated sample after ``reset_gap``
        samples without an update (a new contact), θ kept.
    reset_gap : int, default 100
        Samples without an update that make the next update a contact onset [samples].
    """

    method = "kelvin-voigt"
    _code = rls.KV
    _defaults = {**RLS_OPTIONS, **COMMON_OPTIONS, **RECORDING_DEFAULTS,
                 "initial_covariance": 1e12}

    def _configure(self, opts, prm):
        prm[rls.M_MODEL] = codes.REG_KV
        return 2, [float(opts["initial_stiffness"]), float(opts["initial_damping"])]
