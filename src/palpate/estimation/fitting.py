"""Offline reference fits of a recording with :func:`scipy.optimize.least_squares`.

These give the "ground truth" of a recording against which the online estimators of
:mod:`palpate.estimation.recursive` are judged: the whole record is fitted at once, with no
forgetting, no gate dynamics and no recursion.

* :func:`fit_kelvin_voigt` -- F = K δ + D δ̇ (3.5);
* :func:`fit_hunt_crossley` -- F = (k + λ δ̇) δⁿ (3.8).

Both accept ``observer_cutoff``/``sample_time`` to fit the model *through* the reaction force
observer's first-order low-pass (forward Euler with one sample delay, as the RFOB of the
thesis' Appendix A), which removes the observer's lag from the damping estimate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["FitResult", "fit_kelvin_voigt", "fit_hunt_crossley"]


@dataclass(frozen=True)
class FitResult:
    """Result of an offline fit.

    Attributes
    ----------
    model : str
        "kelvin-voigt" or "hunt-crossley".
    parameters : dict
        ``stiffness`` (N/m^n), ``damping`` (N s/m^(n+1)), ``exponent`` (-; 1 for KV).
    std : dict
        Standard deviations of the parameters from the Gauss-Newton covariance
        σ² (JᵀJ)⁻¹ (NaN where not identifiable).
    covariance : ndarray
        Covariance of the fitted parameters (KV: K, D; HC: k, λ, n).
    rmse : float
        Root mean square force residual (N).
    nrmse : float
        ``rmse`` divided by the range (max − min) of the fitted force (-).
    samples : int
        Number of samples used (those with δ > ``min_penetration``).
    success : bool
        Solver status (``least_squares(...).success``).
    residuals : ndarray
        Force residuals f − F̂ on the used samples (N).
    """

    model: str
    parameters: dict
    std: dict
    covariance: np.ndarray
    rmse: float
    nrmse: float
    samples: int
    success: bool
    residuals: np.ndarray = field(repr=False)


def _prepare(x, v, f, min_penetration, observer_cutoff, sample_time):
    x = np.asarray(x, dtype=float).reshape(-1)
    v = np.asarray(v, dtype=float).reshape(-1)
    f = np.asarray(f, dtype=float).reshape(-1)
    if not (x.shape == v.shape == f.shape):
        raise ValueError(f"x, v and f must have the same length, got {x.size}, {v.size}, {f.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
        raise ValueError("x, v and f must be finite")
    if observer_cutoff is None:
        mask = x > min_penetration
        if mask.sum() < 3:
            raise ValueError(f"fewer than 3 samples with penetration > {min_penetration} m")
        return x, v, f, mask, None
    if sample_time is None or not sample_time > 0 or not observer_cutoff > 0:
        raise ValueError("observer_cutoff needs a positive sample_time (s) and cutoff (rad/s)")
    a = float(observer_cutoff) * float(sample_time)
    mask = (x > min_penetration) & (np.arange(x.size) > 0)
    if mask.sum() < 3:
        raise ValueError(f"fewer than 3 samples with penetration > {min_penetration} m")
    return x, v, f, mask, a


def _observe(u, a):
    """y_k = y_{k-1} + (u_{k-1} - y_{k-1}) a, y_0 = 0 (the listing's RFOB discretization)."""
    if a is None:
        return u
    from ..core.filters import observer_lowpass

    u2 = np.ascontiguousarray(u, dtype=float).reshape(u.shape[0], -1)
    y = np.empty_like(u2)
    observer_lowpass(u2, float(a), np.zeros(u2.shape[1]), y)
    return y.reshape(u.shape)


def _result(model, names, sol, res, f_used, scale_back):
    from scipy.linalg import svd

    n = res.size
    p = sol.x.size
    rmse = float(np.sqrt(np.mean(res ** 2)))
    rng = float(np.ptp(f_used)) if f_used.size else 0.0
    nrmse = rmse / rng if rng > 0 else math.inf
    # covariance sigma^2 (J^T J)^-1 via SVD of the Jacobian in the solver's coordinates
    J = sol.jac
    _, s, Vt = svd(J, full_matrices=False)
    tol = np.finfo(float).eps * max(J.shape) * (s[0] if s.size else 0.0)
    s2 = float(np.sum(res ** 2)) / max(n - p, 1)
    if s.size and s[-1] > tol:
        cov = (Vt.T / s ** 2) @ Vt * s2
    else:
        cov = np.full((p, p), np.nan)
    cov = scale_back(cov)
    par = dict(zip(names, (float(t) for t in scale_back(None, sol.x))))
    std = {k: float(math.sqrt(cov[i, i])) if np.isfinite(cov[i, i]) and cov[i, i] >= 0 else math.nan
           for i, k in enumerate(names)}
    if "exponent" not in par:
        par["exponent"] = 1.0
        std["exponent"] = 0.0
    return FitResult(model=model, parameters=par, std=std, covariance=cov, rmse=rmse, nrmse=nrmse,
                     samples=int(n), success=bool(sol.success), residuals=res)


def fit_kelvin_voigt(x, v, f, *, min_penetration=0.0, observer_cutoff=None, sample_time=None,
                     loss="linear", f_scale=1.0, elastic=False) -> FitResult:
    """Fit F = K δ + D δ̇ (3.5) to a recording by least squares.

    Parameters
    ----------
    x, v, f : array_like, shape (N,)
        Penetration δ (m), its rate δ̇ (m/s) and the contact force (N).
    min_penetration : float
        Samples with δ ≤ this (m) are left out (and the model force there is 0).
    observer_cutoff, sample_time : float, optional
        Fit the model through the observer low-pass of cutoff G (rad/s), sample time T (s).
    loss, f_scale
        Passed to :func:`scipy.optimize.least_squares` (robust losses, e.g. "soft_l1").
    elastic : bool
        Fit the elastic part F = K δ alone (when the excitation cannot separate D from K);
        ``damping`` and its std are then NaN.

    Returns
    -------
    FitResult
        ``parameters`` stiffness K (N/m), damping D (N s/m), exponent 1.
    """
    from scipy.optimize import least_squares

    x, v, f, mask, a = _prepare(x, v, f, min_penetration, observer_cutoff, sample_time)
    inside = x > min_penetration
    cols = [np.where(inside, x, 0.0)] + ([] if elastic else [np.where(inside, v, 0.0)])
    basis = np.stack(cols, axis=1)
    basis = _observe(basis, a)[mask]
    fu = f[mask]
    sc = np.maximum(np.sqrt(np.mean(basis ** 2, axis=0)), 1e-300)  # column scaling
    A = basis / sc
    th0 = np.linalg.lstsq(A, fu, rcond=None)[0]

    def resid(t):
        return fu - A @ t

    sol = least_squares(resid, th0, jac=lambda t: -A, method="lm" if loss == "linear" else "trf",
                        loss=loss, f_scale=f_scale)

    def back(cov, t=None):
        if cov is None:
            return t / sc
        return cov / np.outer(sc, sc)

    sol.jac = -A
    if elastic:
        r = _result("kelvin-voigt", ["stiffness"], sol, resid(sol.x), fu, back)
        r.parameters["damping"], r.std["damping"] = math.nan, math.nan
        return r
    return _result("kelvin-voigt", ["stiffness", "damping"], sol, resid(sol.x), fu, back)


def fit_hunt_crossley(x, v, f, *, initial=None, min_penetration=0.0, observer_cutoff=None,
                      sample_time=None, loss="linear", f_scale=1.0, elastic=False) -> FitResult:
    """Fit F = (k + λ δ̇) δⁿ (3.8) to a recording by nonlinear least squares.

    The fit runs in coordinates (ln k, λ/k, n), started from the logarithmic linear regression
    of Haddadi & Hashtrudi-Zaad (4.30) unless ``initial`` is given, and minimises the force
    residual f − F̂ (no logarithmic approximation).

    Parameters
    ----------
    x, v, f : array_like, shape (N,)
        Penetration δ (m), its rate δ̇ (m/s) and the contact force (N).
    initial : dict, optional
        Start values ``stiffness``, ``damping``, ``exponent``.
    min_penetration : float
        Samples with δ ≤ this (m) are left out (model force 0 there).
    observer_cutoff, sample_time : float, optional
        Fit the model through the observer low-pass of cutoff G (rad/s), sample time T (s).
    loss, f_scale
        Passed to :func:`scipy.optimize.least_squares`.
    elastic : bool
        Fit the elastic part F = k δⁿ alone (λ = 0 in the model); ``damping`` and its std
        are then NaN.

    Returns
    -------
    FitResult
        ``parameters`` stiffness k (N/m^n), damping λ (N s/m^(n+1)), exponent n.
    """
    from scipy.optimize import least_squares

    x, v, f, mask, a = _prepare(x, v, f, min_penetration, observer_cutoff, sample_time)
    inside = x > min_penetration
    lx = np.log(np.where(inside, x, 1.0))
    if initial is None:
        ok = mask & (f > 0)
        if ok.sum() < 3:
            raise ValueError("fewer than 3 samples with positive force for the initial fit")
        A = np.stack([np.ones(ok.sum()), v[ok], lx[ok]], axis=1)
        t0 = np.linalg.lstsq(A, np.log(f[ok]), rcond=None)[0]
    else:
        k0 = float(initial["stiffness"])
        t0 = np.array([math.log(k0), float(initial["damping"]) / k0, float(initial["exponent"])])
    fu = f[mask]
    if elastic:
        return _fit_hc_elastic(lx, inside, mask, fu, t0, a, loss, f_scale, least_squares)

    def model(t):
        e = np.where(inside, np.exp(np.minimum(t[0] + t[2] * lx, 700.0)), 0.0)  # k x^n
        # columns: F, dF/dc, dF/dn (dF/d ln k = F), each through the observer when asked
        u = np.stack([e * (1.0 + t[1] * v), e * v, e * (1.0 + t[1] * v) * lx], axis=1)
        return _observe(u, a)[mask]

    def resid(t):
        return fu - model(t)[:, 0]

    def jac(t):
        return -model(t)

    sol = least_squares(resid, t0, jac=jac, method="lm" if loss == "linear" else "trf",
                        loss=loss, f_scale=f_scale, x_scale="jac")
    th = sol.x
    k = math.exp(th[0])
    G = np.array([[k, 0.0, 0.0], [k * th[1], k, 0.0], [0.0, 0.0, 1.0]])  # d(k, λ, n)/dθ

    def back(cov, t=None):
        if cov is None:
            return np.array([math.exp(t[0]), math.exp(t[0]) * t[1], t[2]])
        return G @ cov @ G.T

    sol.jac = jac(th)
    return _result("hunt-crossley", ["stiffness", "damping", "exponent"], sol, resid(th), fu, back)


def _fit_hc_elastic(lx, inside, mask, fu, t0, a, loss, f_scale, least_squares):
    """F = k δⁿ in coordinates (ln k, n), force residual."""
    t0 = np.array([t0[0], t0[2]])

    def model(t):
        e = np.where(inside, np.exp(np.minimum(t[0] + t[1] * lx, 700.0)), 0.0)
        return _observe(np.stack([e, e * lx], axis=1), a)[mask]

    def resid(t):
        return fu - model(t)[:, 0]

    sol = least_squares(resid, t0, jac=lambda t: -model(t), method="lm" if loss == "linear"
                        else "trf", loss=loss, f_scale=f_scale, x_scale="jac")
    th = sol.x
    k = math.exp(th[0])
    G = np.array([[k, 0.0], [0.0, 1.0]])

    def back(cov, t=None):
        if cov is None:
            return np.array([math.exp(t[0]), t[1]])
        return G @ cov @ G.T

    sol.jac = -model(th)
    r = _result("hunt-crossley", ["stiffness", "exponent"], sol, resid(th), fu, back)
    r.parameters["damping"], r.std["damping"] = math.nan, math.nan
    return r
