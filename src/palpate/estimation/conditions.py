"""Validity conditions of the Hunt-Crossley estimators, from a run's logged signals (§4.5).

In simulation the true parameters are known, so the two sides of the double-stage condition
(4.28) and the approximation (4.29) can be evaluated exactly as the thesis defines them, and
the logarithmic method's condition (4.33) from its own estimates:

* (4.28)  ``|δk + δλ ẋ|  ≪  |ε1 / x^n|`` with ``δk = k̂ − k``, ``δλ = λ̂ − λ``,
  ``ε1 = F − (k̂ + λ̂ ẋ) x^n̂``;
* (4.29)  ``1 − x^δn ≃ −δn ln x`` holds while ``x^δn`` (``δn = n̂ − n``) is close to 1;
* (4.33)  ``|λ̂ ẋ / k̂| ≪ 1``, in practice ``< 0.1``;
* (4.34)  ``|ε̂ / (k̂ x^n̂)| ≪ 1``.

``x`` is the penetration δ (m), ``ẋ`` its rate (the slave's pseudo-derivative velocity, m/s)
and ``F`` the force the estimator sees (the slave RFOB, N).  The values are computed on the
logged rows (every ``simulation.log_every`` steps), where the penetration is positive.
"""
from __future__ import annotations

import numpy as np

__all__ = ["conditions", "THRESHOLD_4_33"]

#: The thesis' practical bound of (4.33) ("0.1 is a threshold selected from experience").
THRESHOLD_4_33 = 0.1


def conditions(signals: dict, truth: dict, force: str = "f_slave_rfob") -> dict:
    """The conditions (4.28), (4.29), (4.33), (4.34) along a run.

    Parameters
    ----------
    signals : dict
        Logged columns (docs/contracts.md, "Logged signals"): ``penetration``,
        ``v_slave_pd``, ``k_hat``, ``lambda_hat``, ``n_hat`` and the force column ``force``.
    truth : dict
        ``stiffness``, ``damping``, ``exponent`` of the simulated environment.
    force : str
        Column of the force the estimator sees.

    Returns
    -------
    dict of ndarray (same length as the signals; NaN where the penetration is not positive)
        ``lhs_4_28`` = |δk + δλ ẋ| [N/m^n], ``rhs_4_28`` = |ε1 / x^n| [N/m^n],
        ``x_delta_n`` = x^δn [-], ``cond_4_33`` = |λ̂ ẋ / k̂| [-],
        ``cond_4_34`` = |ε̂ / (k̂ x^n̂)| [-], ``epsilon1`` [N].
    """
    x = np.asarray(signals["penetration"], dtype=float)
    v = np.asarray(signals["v_slave_pd"], dtype=float)
    f = np.asarray(signals[force], dtype=float)
    k = np.asarray(signals["k_hat"], dtype=float)
    lam = np.asarray(signals["lambda_hat"], dtype=float)
    n = np.asarray(signals["n_hat"], dtype=float)
    k0, l0, n0 = (float(truth["stiffness"]), float(truth["damping"]),
                  float(truth.get("exponent", 1.0)))
    ok = x > 0
    xs = np.where(ok, x, 1.0)
    with np.errstate(all="ignore"):
        xn_hat = xs ** n
        eps1 = f - (k + lam * v) * xn_hat
        lhs = np.abs((k - k0) + (lam - l0) * v)
        rhs = np.abs(eps1 / xs ** n0)
        xdn = xs ** (n - n0)
        c33 = np.abs(lam * v / k)
        c34 = np.abs(eps1 / (k * xn_hat))
    nan = np.nan
    return {"lhs_4_28": np.where(ok, lhs, nan), "rhs_4_28": np.where(ok, rhs, nan),
            "x_delta_n": np.where(ok, xdn, nan), "cond_4_33": np.where(ok, c33, nan),
            "cond_4_34": np.where(ok, c34, nan), "epsilon1": np.where(ok, eps1, nan)}
