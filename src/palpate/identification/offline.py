"""The offline side of :func:`palpate.identify`: the samples the online estimator used, fitted
by least squares (:mod:`palpate.estimation.fitting`) overall and per episode, and the online
parameters' fit metrics on the same samples.

Models: Kelvin-Voigt F = K δ + D δ̇ (3.5) and Hunt-Crossley F = (K + λ δ̇) δⁿ (3.8), with the
penetration δ (m), its rate δ̇ (m/s) and the force F (N).
"""
from __future__ import annotations

import numpy as np

from .._numbers import finite_or_none

__all__ = ["offline_fit", "episode_fit", "fit_dict", "fit_metrics"]


def offline_fit(model: str, d, v, f, elastic: bool):
    """The least-squares fit of the used samples (:mod:`palpate.estimation.fitting`).

    Parameters
    ----------
    model : {"kelvin-voigt", "hunt-crossley"}
    d, v, f : ndarray (M,)
        Penetration (m), its rate (m/s) and the force (N) of the used samples.
    elastic : bool
        Fit the elastic part alone (the damping is not identifiable).

    Returns
    -------
    FitResult
    """
    from ..estimation.fitting import fit_hunt_crossley, fit_kelvin_voigt
    if model == "kelvin-voigt":
        return fit_kelvin_voigt(d, v, f, elastic=elastic)
    return fit_hunt_crossley(d, v, f, elastic=elastic)


def episode_fit(model: str, d, v, f, elastic: bool) -> dict:
    """Per-episode offline fit: Kelvin-Voigt is linear, so its least-squares solution comes
    from numpy.linalg.lstsq directly; Hunt-Crossley uses scipy's least_squares.

    Parameters are those of :func:`offline_fit`; returns a JSON-ready dict
    (``parameters``, ``rmse`` (N), ``nrmse``, ``samples``, and ``method`` or ``std``,
    ``success``).
    """
    if model != "kelvin-voigt":
        return fit_dict(offline_fit(model, d, v, f, elastic), elastic)
    A = d[:, None] if elastic else np.column_stack((d, v))
    sc = np.sqrt(np.mean(A * A, axis=0))
    sc[sc == 0] = 1.0
    th, *_ = np.linalg.lstsq(A / sc, f, rcond=None)
    th = th / sc
    res = f - A @ th
    rmse = float(np.sqrt(np.mean(res ** 2)))
    rngf = float(np.ptp(f))
    par = {"stiffness": finite_or_none(th[0]),
           "damping": None if elastic else finite_or_none(th[1]), "exponent": 1.0}
    return {"parameters": par, "rmse": finite_or_none(rmse),
            "nrmse": finite_or_none(rmse / rngf) if rngf else None,
            "samples": int(f.size), "method": "numpy.linalg.lstsq"}


def fit_dict(r, elastic: bool) -> dict:
    """A :class:`~palpate.estimation.fitting.FitResult` as a JSON-ready dict: ``parameters``,
    ``std``, ``rmse`` (N), ``nrmse``, ``samples``, ``success`` (non-finite values as None; no
    damping when ``elastic``)."""
    par = {k: finite_or_none(v) for k, v in r.parameters.items()}
    std = {k: finite_or_none(v) for k, v in r.std.items()}
    if elastic:
        par["damping"] = std["damping"] = None
    return {"parameters": par, "std": std, "rmse": finite_or_none(r.rmse),
            "nrmse": finite_or_none(r.nrmse),
            "samples": r.samples, "success": r.success}


def fit_metrics(model: str, p: dict, d, v, f) -> dict:
    """``rmse`` (N) and ``nrmse`` (over the force's range) of the parameters ``p``
    (``stiffness``, ``damping``, ``exponent``) on the samples ``d`` (m), ``v`` (m/s), ``f`` (N),
    with the model's force (3.5) or (3.8)."""
    k = p["stiffness"]
    lam = p["damping"] or 0.0
    n = 1.0 if model == "kelvin-voigt" else p["exponent"]
    fh = (k + lam * v) * d ** n if model == "hunt-crossley" else k * d + lam * v
    res = f - fh
    rmse = float(np.sqrt(np.mean(res ** 2)))
    rngf = float(np.ptp(f))
    return {"rmse": finite_or_none(rmse),
            "nrmse": finite_or_none(rmse / rngf) if rngf > 0 else None}
