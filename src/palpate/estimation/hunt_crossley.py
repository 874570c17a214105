"""The Hunt-Crossley estimators of F = (k + λ δ̇) δⁿ: the double stage of Appendix A (4.27-4.29),
the single-stage logarithmic RLS (4.30-4.34) and the unbiased recursive Gauss-Newton.
"""
from __future__ import annotations

import numpy as np

from ..core import codes
from ..core.estimation import recursive as rls
from .estimator import Estimator
from .options import (COMMON_OPTIONS, HC_OPTIONS, RECORDING_DEFAULTS, RLS_OPTIONS,
                      STAGE_CODES, WEIGHTING_CODES, choice, log_theta0, set_exponent_bounds)

__all__ = ["HuntCrossleyDoubleStage", "HuntCrossleyLog", "HuntCrossleyGaussNewton"]


class HuntCrossleyDoubleStage(Estimator):
    """Double-stage Hunt-Crossley estimator (4.27, Diolaiti et al.), as Appendix A.

    Stage 1: RLS on ψ1 = [δ^n̂, δ^n̂ δ̇] for θ1 = [k, λ], y1 = f.  Stage 2: scalar RLS on
    ψ2 = ln δ for n, y2 = ln(f / (k̂ + λ̂ δ̇)), with n̂ clamped at ``min_exponent`` (1).  The
    error-dependent β (4.23) is computed from stage 1's error and used by both stages at the
    next sample.  θ = [k, λ, n]; P = blockdiag(P1, r).

    With ``observer_cutoff`` set, ψ1 is passed through the observer's low-pass and stage 2
    becomes the matching scalar Gauss-Newton step on ln(f / (k̂ LP(δ^n̂) + λ̂ LP(δ^n̂ δ̇))).

    Parameters
    ----------
    **options
        Keyword options: those of :class:`KelvinVoigtRLS` (``initial_stiffness`` k0 in N/m^n,
        ``initial_damping`` λ0 in N s/m^(n+1)) with the listing's defaults, and those below;
        any other keyword is a ValueError.

    Other Parameters
    ----------------
    forgetting : {"constant", "exponential", "error-dependent"}, default "error-dependent"
        As :class:`KelvinVoigtRLS`; the error-dependent β (4.23) comes from stage 1's force
        error.
    forgetting_factor : float, default 0.99
        β of the constant law and β0 of the error-dependent one [-].
    anti_windup : {"none", "trace", "directional"}, default "none"
        As the listing: no anti-windup.
    initial_stiffness : float, default 1e3
        k0 [N/m^n].
    initial_damping : float, default 1e2
        λ0 [N s/m^(n+1)].
    initial_covariance : float or sequence of float, default 100.0
        P1 at the start (the listing's GAMMA), scalar or per parameter; only the k and λ
        values are used.
    initial_exponent : float, default 1.5
        n0 [-].
    exponent_initial_covariance : float, default 0.001
        r, stage 2's initial covariance (the listing's r), positive.
    stage1, stage2 : {"appendix-basic", "standard", "fixed"}, default "standard"
        Variant of each stage in the listing's order of operations (KL_EST / N_EST = 0, 1,
        2); "fixed" does not update that stage.
    min_exponent : float, default 1.0
        Lower clamp of n̂ [-].
    max_exponent : float, default inf
        Upper clamp of n̂ [-].
    max_damping_ratio : float, default 10.0
        Checked positive [s]; its clamp of λ/k acts in the logarithmic parameterisations
        only.
    """

    method = "double-stage"
    _code = rls.DS
    _defaults = {**RLS_OPTIONS, **COMMON_OPTIONS, **HC_OPTIONS, "anti_windup": "none",
                 "exponent_initial_covariance": 0.001, "stage1": "standard", "stage2": "standard",
                 "min_exponent": 1.0, "max_exponent": np.inf}
    _monitors = ("cond_4_28", "cond_4_29", "cond_4_33", "cond_4_34")

    def _configure(self, opts, prm):
        prm[rls.M_STAGE1] = choice("stage1", opts["stage1"], STAGE_CODES)
        prm[rls.M_STAGE2] = choice("stage2", opts["stage2"], STAGE_CODES)
        set_exponent_bounds(opts, prm)
        return 3, [float(opts["initial_stiffness"]), float(opts["initial_damping"]),
                   float(opts["initial_exponent"])]

    def _configure_covariance(self, opts, prm):
        c = np.broadcast_to(np.asarray(opts["initial_covariance"], dtype=float), (3,))
        prm[rls.M_P0], prm[rls.M_P0 + 1] = c[0], c[1]
        r = float(opts["exponent_initial_covariance"])
        if not r > 0:
            raise ValueError("option exponent_initial_covariance must be positive")
        prm[rls.M_P0 + 2] = r

    def _theta_cov(self):
        C = self._state[rls.S_S2] * self.P
        C[2, 2] = self._state[rls.S_S2N] * self._state[rls.S_P + 8]
        return C


class HuntCrossleyLog(Estimator):
    """Single-stage logarithmic Hunt-Crossley RLS (4.30-4.32, Haddadi & Hashtrudi-Zaad).

    θ = [ln k, λ/k, n], ψ = [1, δ̇, ln δ], y = ln f; k = e^θ1, λ = e^θ1 θ2, n = θ3 (4.32).
    Updates are gated to δ > ``min_penetration`` [1e-4 m] and f > ``min_force`` [0.1 N] (4.34).
    ``f_hat = exp(θᵀψ)``.  With ``observer_cutoff`` the log regressors are low-passed (first-order
    accurate since ln LP(F) ≈ LP(ln F) for slowly varying F).

    Parameters
    ----------
    **options
        Keyword options: those of :class:`KelvinVoigtRLS` (``initial_stiffness`` k0 in N/m^n,
        ``initial_damping`` λ0 in N s/m^(n+1), started as θ0 = [ln k0, λ0/k0, n0], 4.32) with
        the defaults below where they differ, and the Hunt-Crossley ones; any other keyword
        is a ValueError.

    Other Parameters
    ----------------
    initial_stiffness : float, default 1e3
        k0 [N/m^n], positive.
    initial_damping : float, default 1e2
        λ0 [N s/m^(n+1)].
    initial_covariance : float or sequence of float, default 1e6
        P0 of θ = [ln k, λ/k, n], scalar or per parameter.
    min_penetration : float, default 1e-4
        Gate: updates only where δ > ``min_penetration`` [m] (4.34).
    min_force : float, default 0.1
        Gate: updates only where f > ``min_force`` [N] (4.34).
    initial_exponent : float, default 1.5
        n0 [-].
    min_exponent, max_exponent : float, default 0.0, 10.0
        Clamps of n̂ [-] (min < max).
    max_damping_ratio : float, default 10.0
        Clamp of ``|θ2| = |λ/k|`` [s], positive.
    """

    method = "log"
    _code = rls.LOG
    _defaults = {**RLS_OPTIONS, **COMMON_OPTIONS, **HC_OPTIONS, **RECORDING_DEFAULTS,
                 "initial_covariance": 1e6, "min_penetration": 1e-4, "min_force": 0.1}
    _monitors = ("cond_4_33", "cond_4_34")

    def _configure(self, opts, prm):
        prm[rls.M_MODEL] = codes.REG_LOG
        set_exponent_bounds(opts, prm)
        return 3, log_theta0(opts)

class HuntCrossleyGaussNewton(Estimator):
    """Unbiased nonlinear online Hunt-Crossley estimator (recursive Gauss-Newton / PEM).

    Works on F = (k + λδ̇)δⁿ itself.  θ = [ln k, c = λ/k, n] (same coordinates as the log
    method, so the same P0 suits both); prediction F̂ = k (LP(δ^n̂) + c LP(δ^n̂ δ̇)) where LP is
    the observer-matched low-pass (identity when ``observer_cutoff`` is None); residual
    e = ln f − ln F̂ of the *exact* model and Jacobian ψ = ∂ln F̂/∂θ =
    [1, k LP(δⁿδ̇)/F̂, k LP((1 + cδ̇)δⁿ ln δ)/F̂]; RLS with forgetting and anti-windup on (wψ, we).
    With ``weighting="force"`` (default) w = F̂ / F_scale (F_scale a slow average of f, w
    clipped to [0.1, 10], and w = 1 while ``|e| > 0.05`` so transients are not over-weighted)
    so that near convergence the cost is Σ(f − F̂)², the maximum-likelihood cost for additive
    force noise; "none" minimises the relative error.  Cost per sample: one RLS update of size
    3, one ``pow``, two ``log`` and one ``exp``.

    A trust region scales each step so that ``|Δ ln k| ≤ max_log_stiffness_step`` [1] and
    ``|Δn| ≤ max_exponent_step`` [0.2]: a wrong start or an inconsistent transient cannot throw
    the estimate far along the ln k + n ln δ = const valley.

    Parameters
    ----------
    **options
        Keyword options: those of :class:`HuntCrossleyLog` with the defaults below where
        they differ, and those of the trust region and weighting; any other keyword is a
        ValueError.

    Other Parameters
    ----------------
    forgetting : {"constant", "exponential", "error-dependent"}, default "exponential"
        As :class:`KelvinVoigtRLS` (exponential: ``β = 1 - α exp(-μ t)``, 4.22).
    forgetting_factor : float, default 0.99
        β of the constant law and β0 of the error-dependent one [-].
    initial_covariance : float or sequence of float, default 100.0
        P0 of θ = [ln k, λ/k, n], scalar or per parameter.
    weighting : {"force", "none"}, default "force"
        "force": weights w = F̂ / F_scale (maximum likelihood for additive force noise);
        "none": the relative (log) error.
    max_log_stiffness_step : float, default 1.0
        Trust region: largest step of ln k per update [-], positive.
    max_exponent_step : float, default 0.2
        Trust region: largest step of n per update [-], positive.
    """

    method = "gauss-newton"
    _code = rls.GN
    _defaults = {**RLS_OPTIONS, **COMMON_OPTIONS, **HC_OPTIONS, "forgetting": "exponential",
                 "min_penetration": 1e-4, "min_force": 0.1, "weighting": "force",
                 "max_log_stiffness_step": 1.0, "max_exponent_step": 0.2}
    _monitors = ("cond_4_33", "cond_4_34")

    def _configure(self, opts, prm):
        prm[rls.M_WEIGHT] = choice("weighting", opts["weighting"], WEIGHTING_CODES)
        prm[rls.M_STEPK] = float(opts["max_log_stiffness_step"])
        prm[rls.M_STEPN] = float(opts["max_exponent_step"])
        if not (prm[rls.M_STEPK] > 0 and prm[rls.M_STEPN] > 0):
            raise ValueError("options max_log_stiffness_step and max_exponent_step must be "
                             "positive")
        set_exponent_bounds(opts, prm)
        return 3, log_theta0(opts)
