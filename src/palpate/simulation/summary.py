"""The JSON summary of a run (docs/contracts.md), from its logged rows fed block by block:
estimates and convergence times, contact, disturbances, tracking and transparency errors.

Each statistic is fed chunk by chunk and does not depend on how the run was cut into blocks
(in memory or streamed)."""
from __future__ import annotations

import math

import numpy as np

from .._numbers import finite_or_none
from ..core.simulation import layout as L
from ..scenario.build import Scenario

__all__ = ["summarize", "SummaryAccumulator", "Convergence", "converge_time", "Stats"]


class Convergence:
    """First time after which an estimate stays within ``tol`` (relative) of the truth, fed
    chunk by chunk; a non-finite estimate is never within it."""

    def __init__(self, truth, tol=0.02):
        self.truth, self.tol = truth, tol
        self.value = None
        self.seen = False

    def feed(self, t, est):
        """The next chunk: times ``t`` (s) and estimates ``est`` (in the truth's unit)."""
        if self.truth == 0 or len(t) == 0:
            return
        bad = ~(np.abs(est - self.truth) <= self.tol * abs(self.truth))
        if bad.any():
            last = np.flatnonzero(bad)[-1]
            self.value = None if last == len(t) - 1 else float(t[last + 1])
        elif not self.seen or self.value is None:
            self.value = float(t[0])
        self.seen = True


def converge_time(t, est, truth, tol=0.02):
    """First time after which ``est`` stays within ``tol`` (relative) of ``truth`` (None if it
    never settles there, or is not finite at the end)."""
    c = Convergence(truth, tol)
    c.feed(t, est)
    return c.value


class Stats:
    """RMS and maximum absolute value, fed chunk by chunk.

    The squares are summed in fixed segments of :attr:`SEGMENT` values, whatever the chunks,
    so that the result does not depend on how the run was cut into blocks (in memory or
    streamed, short blocks while a decision may reach the loop, long ones after).
    """

    SEGMENT = 1 << 16

    def __init__(self):
        self.sum2, self.max, self.n = 0.0, 0.0, 0
        self._pending, self._count = [], 0  # values not yet in a complete segment

    def feed(self, x):
        """The next chunk of values (copied: the caller's buffer may be reused)."""
        if len(x):
            x = np.array(x, dtype=float)  # (a copy: the caller's buffer is reused)
            self.max = max(self.max, float(np.max(np.abs(x))))
            self.n += len(x)
            self._pending.append(x)
            self._count += len(x)
            if self._count >= self.SEGMENT:
                values = np.concatenate(self._pending)
                full = len(values) - len(values) % self.SEGMENT
                for i in range(0, full, self.SEGMENT):
                    seg = values[i:i + self.SEGMENT]
                    self.sum2 += float(np.sum(seg * seg))
                self._pending = [values[full:]]
                self._count = len(values) - full

    def result(self):
        """``{"rms", "max_abs"}`` of every value fed (None before any, or when not finite)."""
        if self.n == 0:
            return {"rms": None, "max_abs": None}
        sum2 = self.sum2
        if self._count:
            rest = np.concatenate(self._pending)
            sum2 += float(np.sum(rest * rest))
        return {"rms": finite_or_none(math.sqrt(sum2 / self.n)),
                "max_abs": finite_or_none(self.max)}


class SummaryAccumulator:
    """The JSON summary of a run, from its logged rows fed block by block."""

    _COLUMNS = (("stiffness", "k_hat"), ("damping", "lambda_hat"), ("exponent", "n_hat"))

    def __init__(self, sc: Scenario):
        self.sc = sc
        env = sc.environment
        self.truth = {"stiffness": env.stiffness, "damping": env.damping,
                      "exponent": env.exponent if env.model == "hunt-crossley" else 1.0}
        # The exponent has a convergence time only where it is estimated (not for
        # Kelvin-Voigt nor a fixed stage 2).
        est = sc.estimator
        self.columns = self._COLUMNS[:2]
        if env.model == "hunt-crossley" and est.method != "kelvin-voigt" and not (
                est.stage2 == "fixed" and est.method in ("double-stage", "double-stage-rls")):
            self.columns = self._COLUMNS
        self.conv = {key: Convergence(self.truth[key]) for key, _ in self.columns}
        self.tracking, self.transparency, self.estimator_error = Stats(), Stats(), Stats()
        self.final_err = float("nan")
        # the true contact: first logged row with a positive contact force (known in
        # simulation), so that a false or late trigger cannot shift the convergence times
        self.true_contact = None

    def feed(self, sig: dict, state: np.ndarray) -> None:
        """The next logged rows, ``{name: column}`` of docs/contracts.md (SI units)."""
        t = sig["time"]
        if len(t) == 0:
            return
        if self.true_contact is None:
            touching = np.flatnonzero(sig["f_contact"] > 0.0)
            if touching.size:
                self.true_contact = float(t[touching[0]])
        if self.true_contact is not None:
            after = t >= self.true_contact
            for key, col in self.columns:
                self.conv[key].feed(t[after], sig[col][after])
            # the estimator's own error F - F_hat, in contact only (held at 0 before)
            self.estimator_error.feed(sig["f_error"][after])
        settled = t >= self.sc.simulation.transient_time
        self.tracking.feed(sig["x_master"][settled] - sig["x_slave"][settled])
        self.transparency.feed(sig["f_operator"][settled] - sig["f_contact"][settled])
        self.final_err = sig["f_error"][-1]

    def result(self, state: np.ndarray, diverged=None) -> dict:
        """The summary, with the loop's final ``state`` (no convergence times when the run
        ``diverged``)."""
        sc, env = self.sc, self.sc.environment
        triggered = state[L.S_TRIGGER] != 0.0
        estimate = {"stiffness": finite_or_none(state[L.S_EK]),
                    "damping": finite_or_none(state[L.S_ELAMBDA]),
                    "exponent": finite_or_none(state[L.S_EN])}
        conv = {}
        if self.true_contact is not None:
            conv = {key: (None if diverged else self.conv[key].value) for key, _ in self.columns}
        contact_time = finite_or_none(state[L.S_TIME_C]) if triggered else None
        position = finite_or_none(state[L.S_EX_ENV]) if triggered else None
        contact = {"method": sc.contact.method, "time": contact_time, "position": position}
        if position is not None:
            contact["position_error"] = position - env.position
        return {
            "scenario": sc.name,
            "steps": sc.simulation.steps,
            "sample_time": sc.simulation.sample_time,
            "contact": contact,
            "estimate": estimate,
            "estimator": {"method": sc.estimator.method, "truth": self.truth,
                          "true_contact_time": self.true_contact,
                          "converge_time_2pct": conv,
                          "final_force_error": finite_or_none(self.final_err),
                          "force_error": self.estimator_error.result(),
                          "final_beta": finite_or_none(state[L.S_BETA])},
            "events": [],
            "disturbance": {"master": finite_or_none(state[L.S_EFM_DIS]),
                            "slave": finite_or_none(state[L.S_EFS_DIS])},
            "tracking_error": self.tracking.result(),
            # the bilateral force error F_M - F_S (operator against environment, after
            # simulation.transient_time): transparency, not the estimator's error
            "force_error": self.transparency.result(),
        }


def summarize(sc: Scenario, sig: dict, state: np.ndarray) -> dict:
    """The JSON summary of a run (docs/contracts.md, command line)."""
    acc = SummaryAccumulator(sc)
    acc.feed(sig, state)
    return acc.result(state)
