"""Plastic-deformation and rupture detection on the online stiffness estimate (thesis ch. 6,
Table 6.1): :class:`DeformationDetector` over the kernels of :mod:`palpate.core.detection`,
and its per-block :class:`DeformationResult`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .validation import as_series, number

__all__ = ["DeformationResult", "DeformationDetector"]


@dataclass(frozen=True)
class DeformationResult:
    """Per-sample output of :class:`DeformationDetector` for one block.

    Attributes
    ----------
    reference : ndarray (n,)   learned elastic stiffness k_ref, N/m (NaN while not learned)
    flag : bool ndarray (n,)   a stiffness drop has been confirmed (latched until reset)
    trigger : bool ndarray (n,) True at the sample where a drop was confirmed (countermeasure)
    events : list of dict      plastic-deformation / rupture events reported in this block
    """

    reference: np.ndarray = field(repr=False)
    flag: np.ndarray = field(repr=False)
    trigger: np.ndarray = field(repr=False)
    events: list


class DeformationDetector:
    """Plastic-deformation and rupture detection on the online stiffness estimate (ch. 6).

    The converged elastic stiffness ``k_ref`` is learned once the estimate is stable within
    ``tolerance`` over ``settle_time`` (standard deviation and drift between the two halves of
    the window both ``<= tolerance |mean|``); a drop below
    ``(1 - drop_fraction) k_ref`` held for ``hold_time`` confirms plastic flow (``trigger``: the
    moment to start a countermeasure); after ``after_time`` more the event
    ``{"type": "plastic-deformation", "time", "position", "stiffness_before", "stiffness_after",
    "reduction"}`` is reported with ``time``/``position`` at the start of the drop,
    ``stiffness_after`` the mean estimate over the last ``average_time`` and
    ``reduction = 1 - after/before`` (Table 6.1: 96.6%).  Detection latency is therefore
    ``hold_time`` (trigger) and ``hold_time + after_time`` (report) after the estimate falls.

    Rupture: ``{"type": "rupture", "time", "position", "force"}`` when, while in contact, the
    force falls below ``(1 - rupture_fraction)`` x its peak (peak >= ``rupture_min_force``)
    while the slave is more than ``rupture_depth`` beyond the position of the peak, for
    ``rupture_hold_time``; ``force`` is the peak force before the collapse.  Rupture detection
    is armed once the elastic reference has been learned in the current contact, so the
    decaying impact shock of a damped contact is not mistaken for a collapse.

    Parameters
    ----------
    sample_rate : float, default 1e4    Hz of the samples given to :meth:`process`
    settle_time : float, default 0.2    s
    tolerance : float, default 0.05
    check_time : float, default 0.01    s between stability checks
    drop_fraction : float, default 0.5
    hold_time : float, default 0.02     s
    after_time : float, default 0.05    s
    average_time : float, default 0.01  s
    relearn : bool, default True        forget k_ref when contact is lost
    min_stiffness : float, default 0    N/m
    rupture_fraction : float, default 0.5
    rupture_min_force : float, default 0.5   N
    rupture_depth : float, default 1e-4      m
    rupture_hold_time : float, default 0.005 s
    """

    def __init__(self, sample_rate=1e4, settle_time=0.2, tolerance=0.05, check_time=0.01,
                 drop_fraction=0.5, hold_time=0.02, after_time=0.05, average_time=0.01,
                 relearn=True, min_stiffness=0.0, rupture_fraction=0.5, rupture_min_force=0.5,
                 rupture_depth=1e-4, rupture_hold_time=0.005):
        from ..core import detection as K
        self.sample_rate = number("sample_rate", sample_rate, lo=0, lo_open=True)
        pos = dict(lo=0, lo_open=True)
        self.settle_time = number("settle_time", settle_time, **pos)
        self.tolerance = number("tolerance", tolerance, **pos)
        self.check_time = number("check_time", check_time, **pos)
        self.drop_fraction = number("drop_fraction", drop_fraction, lo=0, lo_open=True, hi=1,
                                  hi_open=True)
        self.hold_time = number("hold_time", hold_time, **pos)
        self.after_time = number("after_time", after_time, **pos)
        self.average_time = number("average_time", average_time, lo=0, lo_open=True,
                                 hi=self.after_time)
        self.relearn = bool(relearn)
        self.min_stiffness = number("min_stiffness", min_stiffness, lo=0)
        self.rupture_fraction = number("rupture_fraction", rupture_fraction, lo=0, lo_open=True,
                                     hi=1, hi_open=True)
        self.rupture_min_force = number("rupture_min_force", rupture_min_force, lo=0)
        self.rupture_depth = number("rupture_depth", rupture_depth, lo=0)
        self.rupture_hold_time = number("rupture_hold_time", rupture_hold_time, **pos)
        self.params = K.deformation_params(
            self.sample_rate, self.settle_time, self.tolerance, self.check_time,
            self.drop_fraction, self.hold_time, self.after_time, self.average_time, self.relearn,
            self.min_stiffness, self.rupture_fraction, self.rupture_min_force, self.rupture_depth,
            self.rupture_hold_time)
        self.reset()

    def reset(self):
        """Forget all history."""
        from ..core import detection as K
        self.state, self.ring = K.deformation_init(self.params)
        self.events: list = []

    @property
    def rejected(self) -> int:
        """Samples skipped for a non-finite or absurd t, x, f or (while valid) k."""
        from ..core import detection as K
        return int(self.state[K.DFS_REJECTED])

    @property
    def reference(self):
        """Learned elastic stiffness k_ref (N/m), NaN while not learned."""
        from ..core import detection as K
        return float(self.state[K.DFS_REF]) if self.state[K.DFS_LEARNED] else float("nan")

    def process(self, t, x, f, k, valid=None) -> DeformationResult:
        """Process one block.

        Parameters
        ----------
        t : array_like, shape (n,)
            Time [s], at ``sample_rate``.
        x : array_like, shape (n,)
            Slave position [m].
        f : array_like, shape (n,)
            Contact force [N], compressive-positive (for the rupture detection).
        k : array_like, shape (n,)
            Online stiffness estimate [N/m] (NaN: invalid sample).
        valid : array_like of bool or 0/1, shape (n,), optional
            Contact flag: the samples where ``k`` counts; default all True.

        Returns
        -------
        DeformationResult
            Per-sample learned reference stiffness [N/m], drop flag and trigger, and the
            plastic-deformation and rupture events of the block.
        """
        from ..core import detection as K
        tt = as_series("t", t)
        n = tt.shape[0]
        xx, ff, kk = as_series("x", x, n), as_series("f", f, n), as_series("k", k, n)
        vv = np.ones(n) if valid is None else as_series("valid", valid, n)
        out = np.empty((n, K.DO_NCOLS))
        K.deformation_detector_process(self.params, self.state, self.ring, tt, xx, ff, kk, vv, out)
        ev = []
        for i in np.nonzero(out[:, K.DO_EVENT] == K.EVENT_PLASTIC)[0].tolist() + \
                np.nonzero(out[:, K.DO_EVENT] == K.EVENT_RUPTURE)[0].tolist():
            if out[i, K.DO_EVENT] == K.EVENT_PLASTIC:
                ev.append({"type": "plastic-deformation", "time": float(out[i, K.DO_EV_TIME]),
                           "position": float(out[i, K.DO_EV_POSITION]),
                           "stiffness_before": float(out[i, K.DO_EV_BEFORE]),
                           # an elastic model fitted to the onset of plastic flow can
                           # dip below zero: a finding, reported as it is (not clipped)
                           "stiffness_after": float(out[i, K.DO_EV_AFTER]),
                           "reduction": float(out[i, K.DO_EV_REDUCTION]),
                           "reported_time": float(tt[i])})
            else:
                ev.append({"type": "rupture", "time": float(out[i, K.DO_EV_TIME]),
                           "position": float(out[i, K.DO_EV_POSITION]),
                           "force": float(out[i, K.DO_EV_FORCE]),
                           "reported_time": float(tt[i])})
        ev.sort(key=lambda e: e["reported_time"])
        self.events.extend(ev)
        return DeformationResult(reference=out[:, K.DO_REFERENCE], flag=out[:, K.DO_FLAG] != 0,
                                 trigger=out[:, K.DO_EVENT] == K.EVENT_DROP, events=ev)
