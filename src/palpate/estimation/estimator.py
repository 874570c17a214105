"""The base class of the online estimators and what it shares with the pure-function twin
(:mod:`palpate.estimation.recursive`): :class:`Estimator` (option handling, state arrays and
the kernel calls of :mod:`palpate.core.estimation.recursive`), its per-sample record
:class:`EstimatorTrace`, and the conversion of input samples (:func:`as_series`,
:func:`as_block`, :func:`as_scalar`).

The families derive from :class:`Estimator`: :mod:`.kelvin_voigt`, :mod:`.hunt_crossley`
(double stage, logarithmic, Gauss-Newton) and :mod:`.regressions` (Kalman, NLMS, sliding
window).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core import codes
from ..core.estimation import recursive as rls
from .options import (ANTI_WINDUP_CODES, FORGETTING_CODES, MAX_INITIAL_COVARIANCE,
                      OBSERVER_CODES, RESET_CODES, check_numeric_options, choice)

__all__ = ["EstimatorTrace", "Estimator", "as_series", "as_block", "as_scalar"]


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


def as_series(name, a):
    """One input block as contiguous float64 (converted once, so each kernel compiles for one
    signature).

    Parameters
    ----------
    name : str
        The input's name (``"x"``, ``"v"``, ``"f"``), for the messages.
    a : array_like
        Real numbers, one sample per element (a scalar is one sample).

    Returns
    -------
    ndarray of float64, shape (N,)

    Raises
    ------
    TypeError
        For non-numeric input.
    ValueError
        For more than one dimension.
    """
    arr = np.asarray(a)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be real numbers, got {type(a).__name__} "
                        f"of dtype {arr.dtype}")
    if arr.ndim > 1:
        raise ValueError(f"{name} must be one-dimensional (one sample per element), "
                         f"got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64).reshape(-1)


def as_block(x, v, f):
    """The three inputs of a block as :func:`as_series`, of one length.

    Parameters
    ----------
    x, v, f : array_like
        Penetration δ (m), its rate δ̇ (m/s) and the contact force (N).

    Returns
    -------
    (x, v, f) : tuple of ndarray of float64, shape (N,)

    Raises
    ------
    TypeError, ValueError
        As :func:`as_series`; ValueError also for different lengths.
    """
    x, v, f = as_series("x", x), as_series("v", v), as_series("f", f)
    if not (x.shape == v.shape == f.shape):
        raise ValueError(f"x, v and f must have the same length, got {x.size}, {v.size}, {f.size}")
    return x, v, f


_REAL = (int, float, np.integer, np.floating)


def as_scalar(name, value) -> float:
    """One sample as a Python float.

    Parameters
    ----------
    name : str
        The input's name, for the message.
    value : int, float, numpy scalar or 0-d array
        The sample (its unit is the input's: m, m/s or N).

    Raises
    ------
    TypeError
        For anything that is not a real number.
    """
    if isinstance(value, _REAL):
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf":
        return float(value)
    raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r:.40}")

class Estimator:
    """Base class: option handling, state arrays and the kernel calls.

    Subclasses define ``method`` (registry name), ``_code`` (kernel method code), ``_defaults``
    (option table) and :meth:`_configure` (fill the method-specific parameter entries).

    Parameters
    ----------
    **options
        Keyword options of the subclass (its ``_defaults``, documented in its docstring),
        each overriding its default; numeric ones must be finite (``min_exponent``,
        ``max_exponent`` and ``max_trace`` may be infinite).

    Raises
    ------
    ValueError
        Naming an option the class does not take (and the allowed ones), or a value out of
        its range.
    TypeError
        For a numeric option that is not a number.
    """

    method = ""
    _code = -1
    _defaults: dict[str, Any] = {}
    _monitors: tuple = ()

    def __init__(self, **options):
        unknown = sorted(set(options) - set(self._defaults))
        if unknown:
            raise ValueError(f"{type(self).__name__} ({self.method!r}) has no option "
                             f"{unknown[0]!r}; allowed options: "
                             + ", ".join(sorted(self._defaults)))
        opts = dict(self._defaults)
        opts.update(options)
        check_numeric_options(type(self).__name__, opts)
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
            prm[rls.M_FF] = choice("forgetting", opts["forgetting"], FORGETTING_CODES)
            b = float(opts["forgetting_factor"])
            if not 0.0 < b <= 1.0:
                raise ValueError(f"option forgetting_factor={b!r} must be in (0, 1]")
            prm[rls.M_BETA0] = b
            prm[rls.M_A1], prm[rls.M_A2], prm[rls.M_A3] = (float(opts["alpha1"]),
                                                           float(opts["alpha2"]),
                                                           float(opts["alpha3"]))
            prm[rls.M_EXPA] = float(opts["exponential_alpha"])
            prm[rls.M_EXPMU] = float(opts["exponential_rate"])
            if not 0.0 <= prm[rls.M_A1] < 1.0 or not 0.0 <= prm[rls.M_EXPA] < 1.0:
                raise ValueError("options alpha1 and exponential_alpha must be in [0, 1)")
        if "anti_windup" in opts:
            prm[rls.M_AW] = choice("anti_windup", opts["anti_windup"], ANTI_WINDUP_CODES)
            mt = opts["max_trace"]
            prm[rls.M_MAXTR] = (float(np.sum(prm[rls.M_P0:rls.M_P0 + 3])) if mt is None
                                else float(mt))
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
        disc = choice("observer_discretization", opts["observer_discretization"], OBSERVER_CODES)
        if G is not None:
            G = float(G)
            if not G > 0:
                raise ValueError(f"option observer_cutoff={G!r} must be positive (rad/s) or None")
            if disc != codes.OBS_EXACT and not G * T < 1.0:
                raise ValueError(f"option observer_cutoff={G!r} must be below 1/sample_time "
                                 f"= {1.0 / T:g} rad/s for the Euler discretisations")
            prm[rls.M_OBS] = disc
            prm[rls.M_OBSA] = -math.expm1(-G * T) if disc == codes.OBS_EXACT else G * T
        prm[rls.M_RESET] = choice("covariance_reset", opts["covariance_reset"], RESET_CODES)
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
            x, v, f = as_scalar("x", x), as_scalar("v", v), as_scalar("f", f)
        self._update_one(self._state, self._prm, self._buf, x, v, f, self._row)
        return self._theta_view.copy()

    def _block(self, x, v, f, want_trace):
        x, v, f = as_block(x, v, f)
        n = x.size
        th = np.empty((n, self._p))
        tr = np.empty((n if want_trace else 1, rls.TRACE_COLS))
        self._update_block(self._state, self._prm, self._buf, x, v, f, th, tr, want_trace,
                           self._row)
        return th, tr

    def update_many(self, x, v, f):
        """Process a block of samples (one kernel call) and return theta after each, (N, p).

        Parameters
        ----------
        x : array_like, shape (N,)
            Penetration δ (m).
        v : array_like, shape (N,)
            Penetration rate δ̇ (m/s).
        f : array_like, shape (N,)
            Contact force (N).

        Returns
        -------
        ndarray, shape (N, p)
            The internal parameter vector θ after each sample.
        """
        return self._block(x, v, f, False)[0]

    def trace(self, x, v, f):
        """Process a block of samples and return an :class:`EstimatorTrace` (one kernel call).

        Parameters
        ----------
        x : array_like, shape (N,)
            Penetration δ (m).
        v : array_like, shape (N,)
            Penetration rate δ̇ (m/s).
        f : array_like, shape (N,)
            Contact force (N).

        Returns
        -------
        EstimatorTrace
            The estimates, predictions, forgetting factor, update flags and condition
            monitors after each sample.
        """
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
    def clamped(self) -> tuple:
        """Names of the parameters whose reported value is a bound of the estimator, not an
        estimate: in the logarithmic parameterisation (``log``, ``gauss-newton``, and the
        regressions with ``model="log"``), ln k within [-30, 60], ``|lambda / k|`` within
        ``max_damping_ratio`` (the damping) and n within [``min_exponent``,
        ``max_exponent``]; for the double stage, n on its bounds.  The bounds act on what is
        reported (for Gauss-Newton, a projection consistent with P), never on the
        recursion's own state: an estimate that leaves them comes back when the data say so.
        """
        state, prm = self._state, self._prm
        if int(prm[rls.M_METHOD]) == codes.DS:
            n = state[rls.S_TH + 2]
            return ("exponent",) if n <= prm[rls.M_NMIN] or n >= prm[rls.M_NMAX] else ()
        if not self.log_parameterised or state[rls.S_NUPD] == 0.0:
            return ()
        return tuple(name for name, (lo, hi), t in
                     zip(("stiffness", "damping", "exponent"), rls.log_bounds(prm),
                         state[rls.S_TH:rls.S_TH + 3]) if not lo < t < hi)

    @property
    def log_parameterised(self) -> bool:
        """Whether theta is [ln k, lambda / k, n] (4.32): the ``log`` and ``gauss-newton``
        methods and the regressions with ``model="log"`` (their standard deviations then
        follow by the delta method)."""
        return rls.log_parameterised(self._prm)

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
        return (f"{type(self).__name__}(stiffness={p['stiffness']:.6g}, "
                f"damping={p['damping']:.6g}, exponent={p['exponent']:.6g}, "
                f"beta={self.beta:.6g})")
