"""The generic regressions on y = ψᵀθ, with the ``model`` option ("log" (4.31),
"kelvin-voigt" (4.26) or "hunt-crossley" with a fixed exponent): the Kalman filter with
random-walk parameters, the normalised LMS and the exact sliding-window least squares.
"""
from __future__ import annotations

import math

import numpy as np

from ..core import codes
from ..core.estimation import recursive as rls
from .estimator import Estimator
from .options import (COMMON_OPTIONS, HC_OPTIONS, MAX_WINDOW, MODEL_CODES, choice, log_theta0,
                      set_exponent_bounds)

__all__ = ["KalmanRLS", "NormalizedGradient", "SlidingWindowLS"]


class _RegressionMixin:
    """``model`` option of the generic regressions: "log" (4.31), "kelvin-voigt" (4.26) or
    "hunt-crossley" (ψ = [δⁿ, δⁿ δ̇] with n = ``initial_exponent`` fixed)."""

    def _model(self, opts, prm):
        m = choice("model", opts["model"], MODEL_CODES)
        prm[rls.M_MODEL] = m
        if opts["min_penetration"] is None:
            opts["min_penetration"] = 1e-4 if m == codes.REG_LOG else 0.0
        if opts["min_force"] is None:
            opts["min_force"] = 0.1 if m == codes.REG_LOG else 0.0
        if m == codes.REG_LOG:
            set_exponent_bounds(opts, prm)
            return 3, log_theta0(opts)
        prm[rls.M_NFIX] = float(opts["initial_exponent"])
        return 2, [float(opts["initial_stiffness"]), float(opts["initial_damping"])]


_REG_OPTIONS = {**COMMON_OPTIONS, **HC_OPTIONS, "model": "log", "min_penetration": None,
                "min_force": None}


class KalmanRLS(_RegressionMixin, Estimator):
    """Kalman filter with random-walk parameters on a linear regression y = ψᵀθ + v.

    θ_k = θ_{k-1} + w, w ~ N(0, diag(``process_noise``)), v ~ N(0, ``measurement_noise``):
    L = Pψ / (R + ψᵀPψ), θ += L e, P ← P − Pψψᵀ P / (R + ψᵀPψ) + Q.  P is the parameter
    covariance itself.

    Parameters
    ----------
    **options
        Keyword options: those below and the common options of :class:`KelvinVoigtRLS`
        (initial values, gate, sample time, observer, covariance reset; no forgetting law),
        with the defaults of :class:`KalmanRLS` (``initial_covariance`` 100); any other
        keyword is a ValueError.

    Other Parameters
    ----------------
    model : {"log", "kelvin-voigt", "hunt-crossley"}, default "log"
        The regression: "log" (4.31, θ = [ln k, λ/k, n]), "kelvin-voigt" (4.26, θ = [K, D])
        or "hunt-crossley" (ψ = [δⁿ, δⁿ δ̇], θ = [k, λ], n = ``initial_exponent`` fixed).
    process_noise : float or sequence of float, default 1e-9
        Q, the random-walk variance of θ per sample (scalar or per parameter), >= 0 (units
        of θ²).
    measurement_noise : float, default 1e-4
        R, the variance of v, > 0 (units of y²: ln² for "log", N² otherwise).
    anti_windup : {"none", "trace", "directional"}, default "trace"
        Bound of trace(P) (as :class:`KelvinVoigtRLS`).
    max_trace : float, optional
        That bound; default (None): the trace of the initial covariance.
    min_penetration : float, optional
        Gate [m]; default (None): 1e-4 for "log", 0 otherwise.
    min_force : float, optional
        Gate [N]; default (None): 0.1 for "log", 0 otherwise.
    initial_stiffness, initial_damping : float, default 1e3, 1e2
        k0 [N/m^n] (K0 [N/m]) and λ0 [N s/m^(n+1)] (D0 [N s/m]).
    initial_exponent : float, default 1.5
        n0 of "log", the fixed n of "hunt-crossley" [-].
    min_exponent, max_exponent, max_damping_ratio : float, default 0.0, 10.0, 10.0
        Clamps of n [-] and of ``|λ/k|`` [s] ("log" only), as :class:`HuntCrossleyLog`.
    """

    method = "kalman"
    _code = rls.KALMAN
    _defaults = {**_REG_OPTIONS, "process_noise": 1e-9, "measurement_noise": 1e-4,
                 "anti_windup": "trace", "max_trace": None}

    def _configure(self, opts, prm):
        p, th = self._model(opts, prm)
        q = np.broadcast_to(np.asarray(opts["process_noise"], dtype=float), (p,))
        if np.any(q < 0) or not np.all(np.isfinite(q)):
            raise ValueError("option process_noise must be non-negative and finite")
        prm[rls.M_Q:rls.M_Q + p] = q
        r = float(opts["measurement_noise"])
        if not r > 0:
            raise ValueError("option measurement_noise must be positive")
        prm[rls.M_RNOISE] = r
        return p, th

    def _theta_cov(self):
        return self.P


class NormalizedGradient(_RegressionMixin, Estimator):
    """Normalised least-mean-squares: θ += μ e ψ / (ε + ψᵀψ).

    Cheapest method; no covariance (``P`` stays at its initial value and ``std`` is NaN).

    Parameters
    ----------
    **options
        Keyword options: ``model``, the gate, initial values and exponent clamps as
        :class:`KalmanRLS`, the other common options of :class:`KelvinVoigtRLS`, and those
        below; any other keyword is a ValueError.

    Other Parameters
    ----------------
    model : {"log", "kelvin-voigt", "hunt-crossley"}, default "log"
        The regression (as :class:`KalmanRLS`).
    step_size : float, default 0.5
        μ, in (0, 2) [-].
    regularization : float, default 1e-9
        ε of the normalisation, > 0 (units of ψᵀψ).
    """

    method = "nlms"
    _code = rls.NLMS
    _defaults = {**_REG_OPTIONS, "step_size": 0.5, "regularization": 1e-9}

    def _configure(self, opts, prm):
        p, th = self._model(opts, prm)
        mu = float(opts["step_size"])
        if not 0 < mu < 2:
            raise ValueError(f"option step_size={mu!r} must be in (0, 2)")
        prm[rls.M_MU] = mu
        prm[rls.M_EPS] = float(opts["regularization"])
        if not prm[rls.M_EPS] > 0:
            raise ValueError(f"option regularization={opts['regularization']!r} must be > 0")
        return p, th

    @property
    def std(self):
        return {"stiffness": math.nan, "damping": math.nan, "exponent": math.nan}

    parameters_std = std


class SlidingWindowLS(_RegressionMixin, Estimator):
    """Finite-history least squares: θ = argmin Σ_{last N updates} (y − ψᵀθ)².

    Exact (equals ``numpy.linalg.lstsq`` on the last ``window`` gated samples): the Gram matrix
    is updated by a rank-1 add and a rank-1 downdate, recomputed from the ring buffer every
    ``window`` rows, and solved by a Jacobi-scaled Cholesky factorisation; P = (ΨᵀΨ)⁻¹.
    θ keeps its previous value until the window is full rank.

    Parameters
    ----------
    **options
        Keyword options: ``model``, the gate, initial values and exponent clamps as
        :class:`KalmanRLS`, the other common options of :class:`KelvinVoigtRLS`
        (``initial_covariance`` unused), and ``window``; any other keyword is a ValueError.

    Other Parameters
    ----------------
    model : {"log", "kelvin-voigt", "hunt-crossley"}, default "log"
        The regression (as :class:`KalmanRLS`).
    window : int, default 1000
        N, the gated samples of the least squares [samples], an integer in [p, 1e7].
    """

    method = "sliding-window"
    _code = rls.SW
    _defaults = {**_REG_OPTIONS, "window": 1000}

    def _configure(self, opts, prm):
        p, th = self._model(opts, prm)
        w0 = opts["window"]
        if not (float(w0).is_integer() and p <= w0 <= MAX_WINDOW):
            raise ValueError(f"option window={w0!r} must be an integer in [{p}, {MAX_WINDOW}]")
        w = int(w0)
        prm[rls.M_WIN] = w
        return p, th
