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
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..core import codes
from ..core.estimation import recursive as rls

__all__ = [
    "EstimatorTrace", "Estimator", "KelvinVoigtRLS", "HuntCrossleyDoubleStage", "HuntCrossleyLog",
    "KalmanRLS", "NormalizedGradient", "SlidingWindowLS", "HuntCrossleyGaussNewton",
    "ESTIMATORS", "make_estimator", "EstimatorState", "initial_state", "step", "run",
]

def _table(names, first=0):
    return {name: float(code) for code, name in enumerate(names[first:], first)}


_FORGETTING = _table(codes.FORGETTING_LAWS)
_OBSERVER = _table(codes.OBSERVER_DISCRETIZATIONS, first=1)  # "off" is observer_cutoff=None
_ANTI_WINDUP = _table(codes.ANTI_WINDUP)
_STAGE = _table(codes.STAGES)
_RESET = {"none": 0.0, "contact-onset": 1.0}
_MODEL = _table(codes.REGRESSIONS)
_WEIGHTING = {"none": 0.0, "force": 1.0}


@dataclass(frozen=True)
class EstimatorTrace:
    """Per-sample record of an estimator run (all arrays of length N).

    Attributes
    ----------
    stiffness, damping, exponent : ndarray
        Estimates after each sample (N/m^n, N s/m^(n+1), -).
    f_hat, error : ndarray
        A-priori force prediction (N) and error ``f - f_hat`` (N) of the last update; held
        where no update took place (as the listing's ``eF``/``eF_err``).
    beta : ndarray
        Forgetting factor after the sample (the one the next update uses, as the listing logs).
    updated : ndarray of bool
        Whether the parameters were updated (gate passed and the update was finite).
    cond_4_28, cond_4_29 : ndarray
        Double stage: ``|Δk + Δλ δ̇| / |ε1/δ^n̂|`` (proxy of 4.28 from this sample's stage-1
        correction) and the stage-2 a-priori error ``|ln(F/((k̂+λ̂δ̇)δ^n̂))| ≈ |δn ln δ|``
        (4.29 holds while it is ≪ 1).  Zero for other methods.
    cond_4_33, cond_4_34 : ndarray
        ``|λ̂ δ̇ / k̂|`` (4.33, keep below 0.1) and ``|ε̂| / (k̂ δ^n̂)`` (4.34, keep ≪ 1), for
        every Hunt-Crossley method; zero for Kelvin-Voigt and where no update took place.
    theta : ndarray, shape (N, p)
        Internal parameter vector after each sample.
    monitors : tuple of str
        Names of the condition fields meaningful for this method.
    """

    stiffness: np.ndarray
    damping: np.ndarray
    exponent: np.ndarray
    f_hat: np.ndarray
    error: np.ndarray
    beta: np.ndarray
    updated: np.ndarray
    cond_4_28: np.ndarray
    cond_4_29: np.ndarray
    cond_4_33: np.ndarray
    cond_4_34: np.ndarray
    theta: np.ndarray
    monitors: tuple = field(default=())


def _series(name, a):
    """One input block as contiguous float64 (converted once, so each kernel compiles for one
    signature); TypeError for non-numeric input, ValueError for more than one dimension."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be real numbers, got {type(a).__name__} "
                        f"of dtype {arr.dtype}")
    if arr.ndim > 1:
        raise ValueError(f"{name} must be one-dimensional (one sample per element), "
                         f"got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64).reshape(-1)


def _as_block(x, v, f):
    x, v, f = _series("x", x), _series("v", v), _series("f", f)
    if not (x.shape == v.shape == f.shape):
        raise ValueError(f"x, v and f must have the same length, got {x.size}, {v.size}, {f.size}")
    return x, v, f


_REAL = (int, float, np.integer, np.floating)


def _scalar(name, value) -> float:
    """One sample as a Python float; TypeError for anything that is not a real number."""
    if isinstance(value, _REAL):
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf":
        return float(value)
    raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r:.40}")


#: Options that may be infinite (an open bound); every other numeric option must be finite.
_MAY_BE_INFINITE = frozenset({"min_exponent", "max_exponent", "max_trace"})
#: Largest initial covariance: beyond it P psi psi^T P overflows and no update survives.
MAX_INITIAL_COVARIANCE = 1e100
#: Largest sliding window (samples): its ring buffer takes 32 bytes a sample.
MAX_WINDOW = 10_000_000


def _check_numeric_options(cls_name, opts):
    """Every numeric option is a real number, finite unless it is an open bound."""
    for k, v in opts.items():
        if v is None or isinstance(v, str):
            continue
        arr = np.asarray(v)
        if arr.dtype.kind not in "biuf":
            raise TypeError(f"{cls_name}: option {k}={v!r} must be a number")
        if np.any(np.isnan(arr)) or (k not in _MAY_BE_INFINITE and not np.all(np.isfinite(arr))):
            raise ValueError(f"{cls_name}: option {k}={v!r} must be finite")


def _choice(name, value, table):
    if value not in table:
        raise ValueError(f"option {name}={value!r} is not allowed; allowed values: "
                         + ", ".join(repr(k) for k in table))
    return table[value]


# Options shared by the RLS family with their defaults (Appendix A constants where it has one).
_RLS_OPTIONS: dict[str, Any] = {
    "forgetting": "error-dependent",   # UPDATE = 1
    "forgetting_factor": 0.99,         # BETA (constant law, and beta_0 of the error law)
    "alpha1": 0.05, "alpha2": 500.0, "alpha3": 2.0,   # (4.23)
    "exponential_alpha": 0.05,         # alpha of (4.22)
    "exponential_rate": 1.0,           # mu of (4.22), 1/s
    "anti_windup": "trace",
    "max_trace": None,                 # default: trace of the initial covariance
}
_COMMON_OPTIONS: dict[str, Any] = {
    "initial_stiffness": 1e3,          # KINIT
    "initial_damping": 1e2,            # LINIT
    "initial_covariance": 100.0,       # GAMMA (scalar or one value per parameter)
    "min_penetration": 0.0,
    "min_force": 0.0,
    "sample_time": 1e-4,               # T
    "observer_cutoff": None,           # rad/s; None = no observer-matched filtering
    "observer_discretization": "euler-delayed",
    "covariance_reset": "none",
    "reset_gap": 100,                  # samples without update that make the next one an onset
}
# No-arg defaults for a recording of unknown material (the listing's closed-loop tuning,
# P0 = 100 and the error-dependent law, stays in the presets, which set it explicitly):
# constant beta = 1 does not forget a stationary material; P0 is set per class to be
# uninformative for its regressors; trace anti-windup stays on.
_RECORDING_DEFAULTS: dict[str, Any] = {"forgetting": "constant", "forgetting_factor": 1.0}
_HC_OPTIONS: dict[str, Any] = {"initial_exponent": 1.5, "min_exponent": 0.0, "max_exponent": 10.0,
                               "max_damping_ratio": 10.0}


class Estimator:
    """Base class: option handling, state arrays and the kernel calls.

    Subclasses define ``method`` (registry name), ``_code`` (kernel method code), ``_defaults``
    (option table) and :meth:`_configure` (fill the method-specific parameter entries).
    """

    method = ""
    _code = -1
    _defaults: dict[str, Any] = {}
    _monitors: tuple = ()

    def __init__(self, **options):
        unknown = sorted(set(options) - set(self._defaults))
        if unknown:
            raise ValueError(f"{type(self).__name__} ({self.method!r}) has no option "
                             f"{unknown[0]!r}; allowed options: " + ", ".join(sorted(self._defaults)))
        opts = dict(self._defaults)
        opts.update(options)
        _check_numeric_options(type(self).__name__, opts)
        self.options = opts
        prm = np.zeros(rls.PARAM_SIZE)
        prm[rls.M_METHOD] = self._code
        prm[rls.M_BETA0] = 1.0
        prm[rls.M_NMIN] = -np.inf
        prm[rls.M_NMAX] = np.inf
        p, th0 = self._configure(opts, prm)
        fixed = rls.FIXED_MODEL.get(self._code)
        if fixed is not None and prm[rls.M_MODEL] != fixed:  # a kernel compiled for one model
            raise ValueError(f"{type(self).__name__}: the {self.method!r} kernel family has "
                             f"only regression model {fixed}")
        self._p = p
        prm[rls.M_P] = p
        prm[rls.M_TH0:rls.M_TH0 + p] = th0
        # covariance
        if "initial_covariance" in opts:
            c = np.broadcast_to(np.asarray(opts["initial_covariance"], dtype=float), (p,))
            if not np.all(np.isfinite(c)) or np.any(c <= 0) or np.any(c > MAX_INITIAL_COVARIANCE):
                raise ValueError(f"option initial_covariance={opts['initial_covariance']!r} "
                                 f"must be positive and at most {MAX_INITIAL_COVARIANCE:g}")
            prm[rls.M_P0:rls.M_P0 + p] = c
        self._configure_covariance(opts, prm)
        # forgetting and anti-windup
        if "forgetting" in opts:
            prm[rls.M_FF] = _choice("forgetting", opts["forgetting"], _FORGETTING)
            b = float(opts["forgetting_factor"])
            if not 0.0 < b <= 1.0:
                raise ValueError(f"option forgetting_factor={b!r} must be in (0, 1]")
            prm[rls.M_BETA0] = b
            prm[rls.M_A1], prm[rls.M_A2], prm[rls.M_A3] = (float(opts["alpha1"]), float(opts["alpha2"]),
                                                        float(opts["alpha3"]))
            prm[rls.M_EXPA] = float(opts["exponential_alpha"])
            prm[rls.M_EXPMU] = float(opts["exponential_rate"])
            if not 0.0 <= prm[rls.M_A1] < 1.0 or not 0.0 <= prm[rls.M_EXPA] < 1.0:
                raise ValueError("options alpha1 and exponential_alpha must be in [0, 1)")
        if "anti_windup" in opts:
            prm[rls.M_AW] = _choice("anti_windup", opts["anti_windup"], _ANTI_WINDUP)
            mt = opts["max_trace"]
            prm[rls.M_MAXTR] = float(np.sum(prm[rls.M_P0:rls.M_P0 + 3])) if mt is None else float(mt)
            if not prm[rls.M_MAXTR] > 0:
                raise ValueError("option max_trace must be positive")
        # gate, sampling, observer-matched filtering, covariance reset
        prm[rls.M_MINPEN] = float(opts["min_penetration"])
        prm[rls.M_MINF] = float(opts["min_force"])
        T = float(opts["sample_time"])
        if not T > 0:
            raise ValueError(f"option sample_time={T!r} must be positive")
        prm[rls.M_T] = T
        G = opts["observer_cutoff"]
        disc = _choice("observer_discretization", opts["observer_discretization"], _OBSERVER)
        if G is not None:
            G = float(G)
            if not G > 0:
                raise ValueError(f"option observer_cutoff={G!r} must be positive (rad/s) or None")
            if disc != codes.OBS_EXACT and not G * T < 1.0:
                raise ValueError(f"option observer_cutoff={G!r} must be below 1/sample_time "
                                 f"= {1.0 / T:g} rad/s for the Euler discretisations")
            prm[rls.M_OBS] = disc
            prm[rls.M_OBSA] = -math.expm1(-G * T) if disc == codes.OBS_EXACT else G * T
        prm[rls.M_RESET] = _choice("covariance_reset", opts["covariance_reset"], _RESET)
        prm[rls.M_RESETGAP] = float(opts["reset_gap"])
        if not prm[rls.M_RESETGAP] >= 0:
            raise ValueError(f"option reset_gap={opts['reset_gap']!r} must be >= 0 (samples)")
        self._prm = prm
        self._state = np.zeros(rls.STATE_SIZE)
        nbuf = int(prm[rls.M_WIN]) if self._code == rls.SW else 1
        self._buf = np.zeros((nbuf, 4))
        self._row = np.zeros(rls.TRACE_COLS)
        self._theta_view = self._state[:p]
        kern = rls.kernels(self._code)  # this family's kernels only (compiled on first use)
        self._update_one = kern.update_one
        self._update_block = kern.update_block
        self._physical = kern.physical
        self.reset()

    # -- subclass hooks ------------------------------------------------------------------------
    def _configure(self, opts, prm):  # pragma: no cover - abstract
        raise NotImplementedError

    def _configure_covariance(self, opts, prm):
        pass

    # -- streaming API -------------------------------------------------------------------------
    def reset(self):
        """Restore the initial parameters, covariance, forgetting factor and filter states."""
        rls.init_state(self._prm, self._state, self._buf)

    def reset_covariance(self):
        """Restore P to its initial value, keeping theta (e.g. at a new contact)."""
        rls.reset_covariance(self._prm, self._state)

    def update(self, x, v, f):
        """Process one sample and return theta (internal parameters, shape (p,)).

        A thin call into one compiled kernel; the inputs are converted to float once (so the
        kernel compiles for one signature), anything else is a TypeError.  A non-finite or
        absurd sample is skipped and counted in :attr:`rejected`.

        Parameters
        ----------
        x : float
            Penetration δ (m).
        v : float
            Penetration rate δ̇ (m/s).
        f : float
            Contact force (N).
        """
        if not (type(x) is float and type(v) is float and type(f) is float):
            x, v, f = _scalar("x", x), _scalar("v", v), _scalar("f", f)
        self._update_one(self._state, self._prm, self._buf, x, v, f, self._row)
        return self._theta_view.copy()

    def _block(self, x, v, f, want_trace):
        x, v, f = _as_block(x, v, f)
        n = x.size
        th = np.empty((n, self._p))
        tr = np.empty((n if want_trace else 1, rls.TRACE_COLS))
        self._update_block(self._state, self._prm, self._buf, x, v, f, th, tr, want_trace,
                           self._row)
        return th, tr

    def update_many(self, x, v, f):
        """Process a block of samples (one kernel call) and return theta after each, (N, p)."""
        return self._block(x, v, f, False)[0]

    def trace(self, x, v, f):
        """Process a block of samples and return an :class:`EstimatorTrace` (one kernel call)."""
        th, tr = self._block(x, v, f, True)
        c = tr.T.copy()
        return EstimatorTrace(stiffness=c[rls.T_K], damping=c[rls.T_LAM], exponent=c[rls.T_N],
                              f_hat=c[rls.T_FHAT], error=c[rls.T_ERR], beta=c[rls.T_BETA],
                              updated=c[rls.T_UPD] != 0.0, cond_4_28=c[rls.T_C428],
                              cond_4_29=c[rls.T_C429], cond_4_33=c[rls.T_C433],
                              cond_4_34=c[rls.T_C434], theta=th, monitors=self._monitors)

    # -- attributes ----------------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        """Internal parameter vector θ (copy), shape (p,)."""
        return self._state[:self._p].copy()

    @property
    def P(self) -> np.ndarray:
        """Covariance matrix P (copy), shape (p, p)."""
        return self._state[rls.S_P:rls.S_P + 9].reshape(3, 3)[:self._p, :self._p].copy()

    @property
    def beta(self) -> float:
        """Forgetting factor the next update will use."""
        return float(self._state[rls.S_BETA])

    @property
    def parameters(self) -> dict[str, float]:
        """Physical estimates: ``stiffness``, ``damping``, ``exponent`` (KV: exponent 1)."""
        k, lam, n = self._physical(self._state, self._prm)
        return {"stiffness": float(k), "damping": float(lam), "exponent": float(n)}

    @property
    def residual_variance(self) -> float:
        """Running mean of the squared a-priori residual (units of the regression output)."""
        return float(self._state[rls.S_S2])

    @property
    def kernel_arrays(self) -> tuple:
        """``(state, prm, buf, row)``: the live arrays of this estimator, for calling
        :func:`palpate.core.estimation.recursive.update_one` /
        :func:`~palpate.core.estimation.recursive.update_block` from other numba code (e.g. a
        simulator loop).  Mutating them mutates the estimator."""
        return self._state, self._prm, self._buf, self._row

    @property
    def rejected(self) -> int:
        """Input samples skipped because x, v or f was not finite or absurdly large
        (:data:`palpate.core.samples.SAMPLE_LIMIT`); they changed nothing."""
        return int(self._state[rls.S_NSKIP])

    @property
    def rejected_updates(self) -> int:
        """Candidate updates rejected because they were not finite."""
        return int(self._state[rls.S_NREJ])

    def _theta_cov(self):
        return self._state[rls.S_S2] * self.P

    @property
    def std(self) -> dict[str, float]:
        """Standard deviations of the physical parameters, from σ²·P (delta method for the
        logarithmic parameterisation); an approximation when forgetting is on."""
        C = self._theta_cov()
        k, lam, n = self._physical(self._state, self._prm)
        log_par = self._code == rls.GN or (self._code != rls.DS and
                                          self._prm[rls.M_MODEL] == codes.REG_LOG)
        if log_par:
            sk = abs(k) * math.sqrt(max(C[0, 0], 0.0))
            vl = lam * lam * C[0, 0] + 2 * lam * k * C[0, 1] + k * k * C[1, 1]
            return {"stiffness": sk, "damping": math.sqrt(max(vl, 0.0)),
                    "exponent": math.sqrt(max(C[2, 2], 0.0))}
        d = np.sqrt(np.maximum(np.diag(C), 0.0))
        return {"stiffness": float(d[0]), "damping": float(d[1]),
                "exponent": float(d[2]) if self._p > 2 else 0.0}

    parameters_std = std

    def __repr__(self):
        p = self.parameters
        return (f"{type(self).__name__}(stiffness={p['stiffness']:.6g}, damping={p['damping']:.6g}, "
                f"exponent={p['exponent']:.6g}, beta={self.beta:.6g})")


def _log_theta0(opts):
    k0 = float(opts["initial_stiffness"])
    if not k0 > 0:
        raise ValueError("option initial_stiffness must be positive for a logarithmic parameterisation")
    return [math.log(k0), float(opts["initial_damping"]) / k0, float(opts["initial_exponent"])]


def _exponent_bounds(opts, prm):
    prm[rls.M_CMAX] = float(opts["max_damping_ratio"])
    if not prm[rls.M_CMAX] > 0:
        raise ValueError("option max_damping_ratio must be positive (s)")
    prm[rls.M_NMIN] = float(opts["min_exponent"])
    prm[rls.M_NMAX] = float(opts["max_exponent"])
    if not prm[rls.M_NMIN] < prm[rls.M_NMAX]:
        raise ValueError("option min_exponent must be smaller than max_exponent")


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
    _defaults = {**_RLS_OPTIONS, **_COMMON_OPTIONS, **_RECORDING_DEFAULTS,
                 "initial_covariance": 1e12}

    def _configure(self, opts, prm):
        prm[rls.M_MODEL] = codes.REG_KV
        return 2, [float(opts["initial_stiffness"]), float(opts["initial_damping"])]


class HuntCrossleyDoubleStage(Estimator):
    """Double-stage Hunt-Crossley estimator (4.27, Diolaiti et al.), as Appendix A.

    Stage 1: RLS on ψ1 = [δ^n̂, δ^n̂ δ̇] for θ1 = [k, λ], y1 = f.  Stage 2: scalar RLS on
    ψ2 = ln δ for n, y2 = ln(f / (k̂ + λ̂ δ̇)), with n̂ clamped at ``min_exponent`` (1).  The
    error-dependent β (4.23) is computed from stage 1's error and used by both stages at the
    next sample.  θ = [k, λ, n]; P = blockdiag(P1, r).

    Options: as :class:`KelvinVoigtRLS` (but ``anti_windup`` defaults to "none", the listing)
    plus ``initial_exponent`` [1.5], ``exponent_initial_covariance`` [0.001] (the listing's r),
    ``stage1``, ``stage2`` ["standard"] | "appendix-basic" | "fixed" (KL_EST/N_EST = 1, 0, 2),
    ``min_exponent`` [1.0], ``max_exponent`` [inf].  With ``observer_cutoff`` set, ψ1 is passed
    through the observer's low-pass and stage 2 becomes the matching scalar Gauss-Newton step
    on ln(f / (k̂ LP(δ^n̂) + λ̂ LP(δ^n̂ δ̇))).
    """

    method = "double-stage"
    _code = rls.DS
    _defaults = {**_RLS_OPTIONS, **_COMMON_OPTIONS, **_HC_OPTIONS, "anti_windup": "none",
                 "exponent_initial_covariance": 0.001, "stage1": "standard", "stage2": "standard",
                 "min_exponent": 1.0, "max_exponent": np.inf}
    _monitors = ("cond_4_28", "cond_4_29", "cond_4_33", "cond_4_34")

    def _configure(self, opts, prm):
        prm[rls.M_STAGE1] = _choice("stage1", opts["stage1"], _STAGE)
        prm[rls.M_STAGE2] = _choice("stage2", opts["stage2"], _STAGE)
        _exponent_bounds(opts, prm)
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

    Options: as :class:`KelvinVoigtRLS` plus ``initial_exponent`` [1.5], ``min_exponent`` [0],
    ``max_exponent`` [10], ``max_damping_ratio`` [10 s] (clamp of |θ2| = |λ/k|).
    """

    method = "log"
    _code = rls.LOG
    _defaults = {**_RLS_OPTIONS, **_COMMON_OPTIONS, **_HC_OPTIONS, **_RECORDING_DEFAULTS,
                 "initial_covariance": 1e6, "min_penetration": 1e-4, "min_force": 0.1}
    _monitors = ("cond_4_33", "cond_4_34")

    def _configure(self, opts, prm):
        prm[rls.M_MODEL] = codes.REG_LOG
        _exponent_bounds(opts, prm)
        return 3, _log_theta0(opts)


class _RegressionMixin:
    """``model`` option of the generic regressions: "log" (4.31), "kelvin-voigt" (4.26) or
    "hunt-crossley" (ψ = [δⁿ, δⁿ δ̇] with n = ``initial_exponent`` fixed)."""

    def _model(self, opts, prm):
        m = _choice("model", opts["model"], _MODEL)
        prm[rls.M_MODEL] = m
        if opts["min_penetration"] is None:
            opts["min_penetration"] = 1e-4 if m == codes.REG_LOG else 0.0
        if opts["min_force"] is None:
            opts["min_force"] = 0.1 if m == codes.REG_LOG else 0.0
        if m == codes.REG_LOG:
            _exponent_bounds(opts, prm)
            return 3, _log_theta0(opts)
        prm[rls.M_NFIX] = float(opts["initial_exponent"])
        return 2, [float(opts["initial_stiffness"]), float(opts["initial_damping"])]


_REG_OPTIONS = {**_COMMON_OPTIONS, **_HC_OPTIONS, "model": "log", "min_penetration": None,
                "min_force": None}


class KalmanRLS(_RegressionMixin, Estimator):
    """Kalman filter with random-walk parameters on a linear regression y = ψᵀθ + v.

    θ_k = θ_{k-1} + w, w ~ N(0, diag(``process_noise``)), v ~ N(0, ``measurement_noise``):
    L = Pψ / (R + ψᵀPψ), θ += L e, P ← P − Pψψᵀ P / (R + ψᵀPψ) + Q.  P is the parameter
    covariance itself.  Options: ``model`` ["log"], ``process_noise`` [1e-9, scalar or per
    parameter], ``measurement_noise`` [1e-4, units of y²], ``anti_windup`` ["trace"],
    ``max_trace``, plus the common options (initial values, gate, observer, reset).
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
    Options: ``model`` ["log"], ``step_size`` μ [0.5, in (0, 2)], ``regularization`` ε [1e-9],
    plus the common options.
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
    θ keeps its previous value until the window is full rank.  Options: ``model`` ["log"],
    ``window`` [1000 samples], plus the common options (``initial_covariance`` unused).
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


class HuntCrossleyGaussNewton(Estimator):
    """Unbiased nonlinear online Hunt-Crossley estimator (recursive Gauss-Newton / PEM).

    Works on F = (k + λδ̇)δⁿ itself.  θ = [ln k, c = λ/k, n] (same coordinates as the log
    method, so the same P0 suits both); prediction F̂ = k (LP(δ^n̂) + c LP(δ^n̂ δ̇)) where LP is
    the observer-matched low-pass (identity when ``observer_cutoff`` is None); residual
    e = ln f − ln F̂ of the *exact* model and Jacobian ψ = ∂ln F̂/∂θ =
    [1, k LP(δⁿδ̇)/F̂, k LP((1 + cδ̇)δⁿ ln δ)/F̂]; RLS with forgetting and anti-windup on (wψ, we).
    With ``weighting="force"`` (default) w = F̂ / F_scale (F_scale a slow average of f, w
    clipped to [0.1, 10], and w = 1 while |e| > 0.05 so transients are not over-weighted) so that
    near convergence the cost is Σ(f − F̂)², the maximum-likelihood cost for additive force noise;
    "none" minimises the relative error.  Cost per sample: one RLS update of size 3, one ``pow``,
    two ``log`` and one ``exp``.

    A trust region scales each step so that |Δ ln k| ≤ ``max_log_stiffness_step`` [1] and
    |Δn| ≤ ``max_exponent_step`` [0.2]: a wrong start or an inconsistent transient cannot throw
    the estimate far along the ln k + n ln δ = const valley.

    Options: as :class:`HuntCrossleyLog` plus ``weighting`` ["force"] | "none",
    ``max_log_stiffness_step``, ``max_exponent_step``.
    """

    method = "gauss-newton"
    _code = rls.GN
    _defaults = {**_RLS_OPTIONS, **_COMMON_OPTIONS, **_HC_OPTIONS, "forgetting": "exponential",
                 "min_penetration": 1e-4, "min_force": 0.1, "weighting": "force",
                 "max_log_stiffness_step": 1.0, "max_exponent_step": 0.2}
    _monitors = ("cond_4_33", "cond_4_34")

    def _configure(self, opts, prm):
        prm[rls.M_WEIGHT] = _choice("weighting", opts["weighting"], _WEIGHTING)
        prm[rls.M_STEPK] = float(opts["max_log_stiffness_step"])
        prm[rls.M_STEPN] = float(opts["max_exponent_step"])
        if not (prm[rls.M_STEPK] > 0 and prm[rls.M_STEPN] > 0):
            raise ValueError("options max_log_stiffness_step and max_exponent_step must be positive")
        _exponent_bounds(opts, prm)
        return 3, _log_theta0(opts)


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
    """Immutable-by-convention state of the functional API (arrays are never mutated)."""

    method: str
    prm: np.ndarray
    state: np.ndarray
    buf: np.ndarray
    p: int


def initial_state(method: str, **options) -> EstimatorState:
    """Initial :class:`EstimatorState` of ``make_estimator(method, **options)``."""
    e = make_estimator(method, **options)
    return EstimatorState(method, e._prm.copy(), e._state.copy(), e._buf.copy(), e._p)


def step(s: EstimatorState, x: float, v: float, f: float) -> tuple[EstimatorState, np.ndarray]:
    """Pure one-sample update: returns ``(new_state, theta)``; ``s`` is left untouched."""
    st = s.state.copy()
    buf = s.buf.copy()
    rls.kernels(int(s.prm[rls.M_METHOD])).update_one(st, s.prm, buf, _scalar("x", x), _scalar("v", v),
                                                   _scalar("f", f), np.zeros(rls.TRACE_COLS))
    return s._replace(state=st, buf=buf), st[:s.p].copy()


def run(method: str, x, v, f, **options) -> np.ndarray:
    """Pure block run from the initial state: theta after each sample, shape (N, p)."""
    s = initial_state(method, **options)
    x, v, f = _as_block(x, v, f)
    th = np.empty((x.size, s.p))
    rls.kernels(int(s.prm[rls.M_METHOD])).update_block(
        s.state, s.prm, s.buf, x, v, f, th, np.empty((1, rls.TRACE_COLS)), False,
        np.zeros(rls.TRACE_COLS))
    return th
