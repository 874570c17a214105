"""Profile least-squares Hunt-Crossley estimator: the force-domain fit, recursively.

F = (k + λ δ̇) δⁿ (3.8) is linear in (k, λ) for a fixed n.  :class:`HuntCrossleyProfileLS`
keeps, for every exponent of a grid, the exact recursive least-squares statistics of that
linear problem, and reports the exponent of least squared *force* error (refined by a
parabola through the grid neighbours) with its (k, λ).  With no forgetting its estimate after
the last sample is the offline force-domain least-squares fit up to the grid refinement, with
no linearisation, no log-transform bias and no dependence on the start: this is why
``palpate identify`` uses it by default for Hunt-Crossley on real soft materials, where the
log-linearised regression (4.31) is biased and a recursive Gauss-Newton can stall in the
ln k + n ln δ valley.

Cost per sample: a few multiply-adds per grid exponent to accumulate the statistics, plus, for
an estimate after every sample (:meth:`update_many`, :meth:`trace`: ``palpate identify``), one
2×2 solve per grid exponent.  :meth:`update_block` solves once per block instead (``palpate
serve``, one reply per datagram) and ends on the same estimate, bit for bit.  One kernel call
per block (:mod:`palpate.core.estimation.profile_ls`).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.estimation import profile_ls as pls
from .estimator import EstimatorTrace

__all__ = ["HuntCrossleyProfileLS"]


class HuntCrossleyProfileLS:
    """Recursive profile least squares for Hunt-Crossley over an exponent grid.

    Options (keywords; defaults in brackets): ``min_exponent`` [0.25], ``max_exponent`` [4.5],
    ``exponent_step`` [0.025] (grid of n); ``forgetting_factor`` [1.0] (constant β on all
    statistics); ``min_penetration`` [0 m]; ``min_force`` [0 N] (gate δ > min, f > min);
    ``initial_stiffness`` [1e3], ``initial_damping`` [1e2], ``initial_exponent`` [1.5]
    (reported until two independent samples arrive); ``sample_time`` [1e-4 s] (unused, for
    interface compatibility).

    Parameters
    ----------
    **options
        The options above, by keyword.

    Attributes
    ----------
    theta : ndarray (3,)   [k, λ, n]
    P : ndarray (3, 3)     covariance of (k, λ, n) (σ² S⁻¹ and σ²·2/cost'' for n)
    parameters, std : dict  stiffness, damping, exponent
    """

    method = "profile"
    _defaults = {"min_exponent": 0.25, "max_exponent": 4.5, "exponent_step": 0.025,
                 "forgetting_factor": 1.0, "min_penetration": 0.0, "min_force": 0.0,
                 "initial_stiffness": 1e3, "initial_damping": 1e2, "initial_exponent": 1.5,
                 "sample_time": 1e-4}
    _monitors = ()

    def __init__(self, **options):
        unknown = sorted(set(options) - set(self._defaults))
        if unknown:
            raise ValueError(f"HuntCrossleyProfileLS ('profile') has no option {unknown[0]!r}; "
                             "allowed options: " + ", ".join(sorted(self._defaults)))
        o = {**self._defaults, **options}
        self.options = o
        lo, hi, h = float(o["min_exponent"]), float(o["max_exponent"]), float(o["exponent_step"])
        if not (0.0 < lo < hi and h > 0 and math.isfinite(hi)):
            raise ValueError("options need 0 < min_exponent < max_exponent and exponent_step > 0")
        m = int(math.floor((hi - lo) / h + 1e-9)) + 1
        if m < 3 or m > 100000:
            raise ValueError(f"the exponent grid has {m} points; it needs 3 to 100000")
        b = float(o["forgetting_factor"])
        if not 0.0 < b <= 1.0:
            raise ValueError(f"option forgetting_factor={b!r} must be in (0, 1]")
        if not float(o["initial_stiffness"]) > 0:
            raise ValueError("option initial_stiffness must be positive")
        self._prm = np.array([lo, h, m, b, float(o["min_penetration"]), float(o["min_force"])])
        self._stats = np.zeros((5, m))
        self._state = np.zeros(pls.S_SIZE)
        self._p = 3
        self.reset()

    def reset(self):
        """Forget all samples."""
        self._stats[:] = 0.0
        self._state[:] = 0.0
        self._state[pls.S_K] = float(self.options["initial_stiffness"])
        self._state[pls.S_LAM] = float(self.options["initial_damping"])
        self._state[pls.S_N] = float(self.options["initial_exponent"])
        self._state[pls.S_CURV] = math.nan

    def reset_covariance(self):
        """Same as :meth:`reset` (the statistics are the covariance)."""
        self.reset()

    @staticmethod
    def _arrays(x, v, f):
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        v = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
        f = np.ascontiguousarray(f, dtype=np.float64).reshape(-1)
        if not (x.shape == v.shape == f.shape):
            raise ValueError(f"x, v and f must have the same length, got {x.size}, {v.size}, "
                             f"{f.size}")
        return x, v, f

    def _block(self, x, v, f, want):
        x, v, f = self._arrays(x, v, f)
        th = np.empty((x.size, 3))
        tr = np.empty((x.size if want else 1, pls.T_COLS))
        pls.update_block(self._prm, self._stats, self._state, x, v, f, th, tr, want)
        return th, tr

    def update(self, x, v, f):
        """One sample; returns theta = [k, λ, n].

        Parameters
        ----------
        x : float or array_like
            Penetration δ (m).
        v : float or array_like
            Penetration rate δ̇ (m/s).
        f : float or array_like
            Contact force (N).
        """
        return self._block([x], [v], [f], False)[0][-1].copy()

    def update_many(self, x, v, f):
        """A block of samples (one kernel call); theta after each, shape (N, 3).

        Parameters
        ----------
        x : float or array_like
            Penetration δ (m).
        v : float or array_like
            Penetration rate δ̇ (m/s).
        f : float or array_like
            Contact force (N).
        """
        return self._block(x, v, f, False)[0]

    def update_block(self, x, v, f):
        """A block of samples with one estimate, after its last sample (one kernel call).

        The statistics, the estimate and the a-priori prediction of the last sample that
        passes the gate are bit-identical to :meth:`update_many` on the same samples; only the
        estimates after the earlier samples of the block are not computed.  Returns theta
        = [k, λ, n] after the block.

        Parameters
        ----------
        x : float or array_like
            Penetration δ (m).
        v : float or array_like
            Penetration rate δ̇ (m/s).
        f : float or array_like
            Contact force (N).
        """
        x, v, f = self._arrays(x, v, f)
        pls.update_block_final(self._prm, self._stats, self._state, x, v, f)
        return self.theta

    def trace(self, x, v, f):
        """A block of samples with the per-sample record (:class:`EstimatorTrace`).

        Parameters
        ----------
        x : float or array_like
            Penetration δ (m).
        v : float or array_like
            Penetration rate δ̇ (m/s).
        f : float or array_like
            Contact force (N).
        """
        th, tr = self._block(x, v, f, True)
        c = tr.T.copy()
        z = np.zeros(th.shape[0])
        return EstimatorTrace(stiffness=c[pls.T_K], damping=c[pls.T_LAM], exponent=c[pls.T_N],
                              f_hat=c[pls.T_FHAT], error=c[pls.T_ERR],
                              beta=np.full(th.shape[0], self._prm[pls.P_BETA]),
                              updated=c[pls.T_UPD] != 0.0, cond_4_28=z, cond_4_29=z,
                              cond_4_33=z, cond_4_34=z, theta=th, monitors=())

    @property
    def theta(self):
        return self._state[[pls.S_K, pls.S_LAM, pls.S_N]].copy()

    @property
    def beta(self):
        return float(self._prm[pls.P_BETA])

    @property
    def samples(self) -> int:
        """Samples that passed the gate."""
        return int(self._state[pls.S_COUNT])

    @property
    def parameters(self):
        return {"stiffness": float(self._state[pls.S_K]), "damping": float(self._state[pls.S_LAM]),
                "exponent": float(self._state[pls.S_N])}

    @property
    def P(self):
        """Covariance of (k, λ, n): σ² S⁻¹ at the best grid exponent, σ² 2/cost''(n) for n."""
        C = np.full((3, 3), math.nan)
        nobs = self._state[pls.S_COUNT]
        j = int(self._state[pls.S_BEST])
        if nobs <= 3:
            return C
        s2 = self._state[pls.S_COST] / (nobs - 3)
        S = np.array([[self._stats[0, j], self._stats[1, j]],
                      [self._stats[1, j], self._stats[2, j]]])
        det = S[0, 0] * S[1, 1] - S[0, 1] ** 2
        if S[1, 1] == 0.0 or not det > 1e-12 * S[0, 0] * S[1, 1]:
            if S[0, 0] > 0:  # damping not excited: the elastic part alone
                C[0, 0] = s2 / S[0, 0]
        else:
            C[:2, :2] = s2 * np.linalg.inv(S)
        curv = self._state[pls.S_CURV]
        C[2, :2] = C[:2, 2] = 0.0
        C[2, 2] = 2.0 * s2 / curv if curv > 0 else math.nan
        return C

    @property
    def std(self):
        d = np.sqrt(np.abs(np.diag(self.P)))
        return {"stiffness": float(d[0]), "damping": float(d[1]), "exponent": float(d[2])}

    parameters_std = std

    @property
    def residual_variance(self):
        nobs = self._state[pls.S_COUNT]
        return float(self._state[pls.S_COST] / nobs) if nobs > 0 else math.nan

    def __repr__(self):
        p = self.parameters
        return (f"HuntCrossleyProfileLS(stiffness={p['stiffness']:.6g}, "
                f"damping={p['damping']:.6g}, exponent={p['exponent']:.6g})")
