"""Options of the online estimators (:mod:`palpate.estimation.recursive`): their defaults
(the constants of Appendix A where it has one), the tables from an option's name to the
code the kernels of :mod:`palpate.core.estimation.recursive` read, and their validation.

* ``RLS_OPTIONS`` -- forgetting (4.22, 4.23) and anti-windup, shared by the RLS family;
* ``COMMON_OPTIONS`` -- initial values, gate, sample time, observer matching and covariance
  reset, shared by every estimator;
* ``RECORDING_DEFAULTS`` -- the no-argument defaults for a recording of unknown material;
* ``HC_OPTIONS`` -- the Hunt-Crossley exponent's start and bounds;
* :func:`check_numeric_options`, :func:`choice` -- validation;
* :func:`log_theta0`, :func:`set_exponent_bounds` -- the logarithmic parameterisation's start
  (4.32) and the exponent's clamp, shared by the Hunt-Crossley estimators and the regressions.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..core import codes
from ..core.estimation import recursive as rls


def _table(names, first=0):
    return {name: float(code) for code, name in enumerate(names[first:], first)}


#: Option value -> kernel code (:mod:`palpate.core.codes`), one table per option.
FORGETTING_CODES = _table(codes.FORGETTING_LAWS)
OBSERVER_CODES = _table(codes.OBSERVER_DISCRETIZATIONS, first=1)  # "off" is observer_cutoff=None
ANTI_WINDUP_CODES = _table(codes.ANTI_WINDUP)
STAGE_CODES = _table(codes.STAGES)
RESET_CODES = {"none": 0.0, "contact-onset": 1.0}
MODEL_CODES = _table(codes.REGRESSIONS)
WEIGHTING_CODES = {"none": 0.0, "force": 1.0}

#: Options that may be infinite (an open bound); every other numeric option must be finite.
_MAY_BE_INFINITE = frozenset({"min_exponent", "max_exponent", "max_trace"})
#: Largest initial covariance: beyond it P psi psi^T P overflows and no update survives.
MAX_INITIAL_COVARIANCE = 1e100
#: Largest sliding window (samples): its ring buffer takes 32 bytes a sample.
MAX_WINDOW = 10_000_000


def check_numeric_options(cls_name, opts):
    """Check that every numeric option is a real number, finite unless it is an open bound.

    Parameters
    ----------
    cls_name : str
        The estimator's class name, for the messages.
    opts : dict
        Option name -> value; ``None`` and strings are not numeric and are skipped.
        ``min_exponent``, ``max_exponent`` and ``max_trace`` may be infinite.

    Raises
    ------
    TypeError
        For a value that is not a number.
    ValueError
        For NaN, or an infinite value of another option.
    """
    for k, v in opts.items():
        if v is None or isinstance(v, str):
            continue
        arr = np.asarray(v)
        if arr.dtype.kind not in "biuf":
            raise TypeError(f"{cls_name}: option {k}={v!r} must be a number")
        if np.any(np.isnan(arr)) or (k not in _MAY_BE_INFINITE
                                     and not np.all(np.isfinite(arr))):
            raise ValueError(f"{cls_name}: option {k}={v!r} must be finite")


def choice(name, value, table):
    """The kernel code of the option value ``value``.

    Parameters
    ----------
    name : str
        Option name, for the message.
    value : str
        The option's value.
    table : dict
        Allowed value -> code (one of the ``*_CODES`` tables).

    Returns
    -------
    float
        The code the kernel reads.

    Raises
    ------
    ValueError
        Naming the allowed values, when ``value`` is not one of them.
    """
    if value not in table:
        raise ValueError(f"option {name}={value!r} is not allowed; allowed values: "
                         + ", ".join(repr(k) for k in table))
    return table[value]


# Options shared by the RLS family with their defaults (Appendix A constants where it has one).
RLS_OPTIONS: dict[str, Any] = {
    "forgetting": "error-dependent",   # UPDATE = 1
    "forgetting_factor": 0.99,         # BETA (constant law, and beta_0 of the error law)
    "alpha1": 0.05, "alpha2": 500.0, "alpha3": 2.0,   # (4.23)
    "exponential_alpha": 0.05,         # alpha of (4.22)
    "exponential_rate": 1.0,           # mu of (4.22), 1/s
    "anti_windup": "trace",
    "max_trace": None,                 # default: trace of the initial covariance
}
COMMON_OPTIONS: dict[str, Any] = {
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
RECORDING_DEFAULTS: dict[str, Any] = {"forgetting": "constant", "forgetting_factor": 1.0}
HC_OPTIONS: dict[str, Any] = {"initial_exponent": 1.5, "min_exponent": 0.0,
                              "max_exponent": 10.0, "max_damping_ratio": 10.0}


def log_theta0(opts):
    """Initial θ of the logarithmic parameterisation (4.32): ``[ln k0, λ0/k0, n0]``.

    Parameters
    ----------
    opts : dict
        The options ``initial_stiffness`` k0 (N/m^n, > 0), ``initial_damping`` λ0
        (N s/m^(n+1)) and ``initial_exponent`` n0 (-).

    Returns
    -------
    list of float
        ``[ln k0, λ0 / k0 (s), n0]``.

    Raises
    ------
    ValueError
        When k0 is not positive.
    """
    k0 = float(opts["initial_stiffness"])
    if not k0 > 0:
        raise ValueError("option initial_stiffness must be positive for a logarithmic "
                         "parameterisation")
    return [math.log(k0), float(opts["initial_damping"]) / k0, float(opts["initial_exponent"])]


def set_exponent_bounds(opts, prm):
    """Write the clamps of the Hunt-Crossley estimate into the kernel parameters ``prm``.

    Parameters
    ----------
    opts : dict
        The options ``max_damping_ratio`` (s, > 0: clamp of ``|λ/k|``), ``min_exponent`` and
        ``max_exponent`` (-, min < max).
    prm : ndarray
        The estimator's parameter array (:mod:`palpate.core.estimation.recursive` layout
        ``M_*``), changed in place.

    Raises
    ------
    ValueError
        For a non-positive ratio or bounds in the wrong order.
    """
    prm[rls.M_CMAX] = float(opts["max_damping_ratio"])
    if not prm[rls.M_CMAX] > 0:
        raise ValueError("option max_damping_ratio must be positive (s)")
    prm[rls.M_NMIN] = float(opts["min_exponent"])
    prm[rls.M_NMAX] = float(opts["max_exponent"])
    if not prm[rls.M_NMIN] < prm[rls.M_NMAX]:
        raise ValueError("option min_exponent must be smaller than max_exponent")
