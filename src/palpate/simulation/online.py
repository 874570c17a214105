"""What runs beside the closed loop, block by block: a library estimator, the dither contact
detector and the deformation detector.

The closed-loop kernel records the slave's full-rate signals of each block (penetration,
pseudo-derivative velocity and acceleration, RFOB force, measured position); this module feeds
them to the streaming estimators and detectors (one kernel call each per block), writes their
outputs into the logged rows, and feeds decisions back to the loop between blocks: the contact
trigger of the dither method (operator motion starts, detected contact position) and the
countermeasure of the deformation detector.  Decisions therefore reach the loop with at most
one block of delay (``BLOCK_STEPS`` samples).
"""
from __future__ import annotations

import math

import numpy as np

from ..core import codes
from ..core.simulation import layout as L
from .._numbers import finite_or_none
from ..scenario.options import (contact_detector_from_scenario,
    deformation_detector_from_scenario, estimator_from_scenario)

__all__ = ["OnlinePipeline", "BLOCK_STEPS", "OPEN_BLOCK_STEPS"]

#: Steps per block when a decision is fed back to the loop (10 ms at T = 1e-4 s).
BLOCK_STEPS = 100
#: Steps per block when nothing is fed back (estimation and monitoring only).
OPEN_BLOCK_STEPS = 10_000
#: Free motion kept for the contact refinement's band (s): bounds the memory of long approaches.
HISTORY_SECONDS = 2.0


class OnlinePipeline:
    """Estimator and detectors fed from the kernel's full-rate trace, block by block.

    Parameters
    ----------
    sc : palpate.scenario.Scenario
        The scenario.
    p : ndarray
        The kernel's packed parameters (:func:`kernel_parameters`).
    """

    def __init__(self, sc, p: np.ndarray):
        self.sc = sc
        self.p = p
        self.T = sc.simulation.sample_time
        self.count = sc.simulation.log_every
        self.events: list[dict] = []
        self.detected_reference = sc.estimator.penetration_reference == "detected"
        self.estimator = estimator_from_scenario(sc)
        self.force_signal = sc.estimator.force_signal  # (the in-loop estimator's: kernel)
        self._force_rng = np.random.default_rng([sc.simulation.seed, 12])
        self.delay = float(sc.estimator.observer_delay) if sc.estimator.observer_matched else 0.0
        self._inertia = None
        if sc.estimator.observer_matched and sc.estimator.inertia_compensation \
                and sc.controller.pseudo_derivative:
            T = sc.simulation.sample_time
            coef = sc.plant.mass * (1.0 / sc.controller.derivative_cutoff - 1.5 * T)
            self._inertia = (coef, sc.controller.dob_cutoff * T)
            self._a_last = 0.0
            self._lp_state = np.zeros(1)
        self._hist = [np.zeros(int(self.delay) + 2), np.zeros(int(self.delay) + 2)]
        self._history: list[np.ndarray] = []
        self._history_rows = 0
        # the refinement looks one window before the first attenuated one; the free-motion band
        # comes from the samples before that: the last HISTORY_SECONDS are plenty, and they
        # bound the memory of a long approach
        win = sc.contact.window / sc.contact.analysis_rate
        self._history_limit = int((HISTORY_SECONDS + 4 * win) / self.T) + 1
        self.contact_refined = None
        # the onset is refined here (_refine_contact), not by the detector
        self.contact = contact_detector_from_scenario(sc, 1.0 / self.T, refine=False)
        self.deformation = deformation_detector_from_scenario(sc, 1.0 / self.T)
        if self.deformation is not None:
            d = sc.deformation
            self._cm_on = d.countermeasure_on
            p[L.P_COUNTERMEASURE] = codes.code(codes.COUNTERMEASURES, d.countermeasure)
            p[L.P_COUNTERMEASURE_FORCE] = d.limit_force
        self.countermeasure_time = None
        self.final = None

    def _refine_contact(self) -> float:
        """Contact position: the detector's onset (first attenuated window), refined by the
        force change point of :func:`palpate.detection.force_onset` from one window before
        it up to the declaration; the free-motion band comes from the force before that.
        Where that finds no onset (e.g. a force rise buried in noise), the detector's own
        refinement (the dither detector's hinge change point), computed only then."""
        from ..detection.detectors import force_onset
        h = np.vstack(self._history)
        self._history, self._history_rows = [], 0
        ev = [e for e in self.contact.events if e.get("type") == "contact"][-1]
        coarse = ev.get("coarse_time", ev["time"])
        window = self.contact.onset_uncertainty
        found = force_onset(h[:, 0], h[:, 1], h[:, 2], coarse - window, h[-1, 0],
                            coarse - window,
                            lag=0.5 / self.sc.controller.dob_cutoff)
        if found is None:  # the detector's own refinement, else its onset
            found = self.contact.refined_onset() or (ev["time"], ev["position"])
        self.contact_refined = found
        return self.contact_refined[1]

    def _compensated(self, f, trace):
        """Remove the RFOB's inertia residual from its force (observer-matched mode).

        The RFOB subtracts ``Mn`` times the derivative of the *pseudo-derivative* velocity,
        which lags the plant's acceleration; what is left reaches its output through the
        observer's low-pass.  With the listing's trapezoidal pseudo-derivative (cutoff Gpd)
        and update order, the residual is ``Mn (1/Gpd - 1.5 T) d(a_pd)/dt`` (measured in the
        closed loop: it explains 97-99 % of the low-passed residual for Gpd = 2000-4000 rad/s).
        Without it the contact ringing biases a small damping (lambda = 1e3 of hc-7.4.3 by
        about -19 %).
        """
        if self._inertia is None:
            return f
        from ..core.filters import observer_lowpass
        a_pd = trace[:, L.TR_A_SLAVE_PD]
        da = np.diff(a_pd, prepend=self._a_last) / self.T
        self._a_last = a_pd[-1]
        coef, alpha = self._inertia
        u = (coef * da).reshape(-1, 1)
        y = np.empty_like(u)
        observer_lowpass(u, float(alpha), self._lp_state, y)
        return f - y[:, 0]

    def _estimator_force(self, f, trace):
        """The force the estimator sees (``estimator.force_signal``): the RFOB (with the
        inertia compensation of the observer-matched mode), a force sensor (the true contact
        force plus ``plant.force_noise`` white noise) or the true contact force."""
        if self.force_signal == "rfob":
            return self._compensated(f, trace)
        true = trace[:, L.TR_F_CONTACT]
        if self.force_signal == "true":
            return true
        sd = self.sc.plant.force_noise
        return true + sd * self._force_rng.standard_normal(true.shape[0]) if sd > 0 else true

    def _delayed(self, delta, v):
        """Delay the regressor signals by ``estimator.observer_delay`` samples (fractional:
        linear interpolation), carrying the history across blocks."""
        d = self.delay
        if d == 0.0:
            return delta, v
        m = int(math.floor(d))
        frac = d - m
        hist = self._hist
        out = []
        for j, sig in enumerate((delta, v)):
            ext = np.concatenate((hist[j], sig))
            cut = ext.shape[0] - sig.shape[0]
            a = ext[cut - m:ext.shape[0] - m]
            b = ext[cut - m - 1:ext.shape[0] - m - 1]
            out.append((1.0 - frac) * a + frac * b)
            hist[j] = ext[-(m + 2):]
        return out[0], out[1]

    def block_steps(self, s: np.ndarray) -> int:
        """Steps of the next block, from the loop's state ``s``: :data:`BLOCK_STEPS` while a
        decision may still reach the loop (the contact not yet declared, a countermeasure not
        yet started), :data:`OPEN_BLOCK_STEPS` once none can.  Every kernel beside the loop is
        streaming, so the block sizes change when a decision arrives, never the results.

        Parameters
        ----------
        s : ndarray
            The loop's state.
        """
        if self.contact is not None and s[L.S_TRIGGER] == 0.0:
            return BLOCK_STEPS
        if (self.deformation is not None and self.p[L.P_COUNTERMEASURE] != 0
                and self.p[L.P_COUNTERMEASURE_ACTIVE] == 0.0):
            return BLOCK_STEPS
        return OPEN_BLOCK_STEPS

    def kernels_ahead(self) -> list:
        """``(dispatcher, sig)`` of the detector kernels that a compiler in another process
        can build ahead of :meth:`warm_up` (:func:`palpate.simulation.compilation.compile_ahead`):
        the contact detector's (the dither detector's sample loop and window analysis) and the
        inertia compensation's low-pass, which :meth:`warm_up` then loads instead of
        compiling.  With the closed loop's kernel it makes the other process's share about
        this one's (the estimator and the shape fit of the contact refinement)."""
        kernels = self.contact.kernels_ahead() if self.contact is not None else []
        if self._inertia is not None:  # the inertia compensation's low-pass
            from numba import typeof
            from ..core.filters import observer_lowpass
            block = typeof(np.empty((0, 1)))
            kernels.append((observer_lowpass, (block, typeof(0.0), typeof(self._lp_state),
                                               block)))
        return kernels

    def warm_up(self, n: int = BLOCK_STEPS) -> None:
        """Compile (or load) the kernels of the estimator and detectors by running a throwaway
        copy of this pipeline on a synthetic block of ``n`` samples at rest, and the contact
        refinement's shape fit (:func:`palpate.detection.force_onset`), which only a real
        contact reaches (best effort: the real run compiles what is still missing).

        Parameters
        ----------
        n : int
            Samples of the synthetic block.
        """
        twin = OnlinePipeline(self.sc, self.p.copy())
        trace = np.zeros((n, L.N_TRACE))
        trace[:, L.TR_TIME] = np.arange(n) * self.T
        log = np.zeros(((n - 1) // self.count + 2, L.N_LOG))
        try:
            # the estimator and the refinement first: meanwhile a compiler in another process
            # may be building kernels_ahead(), which process() then loads
            if twin.estimator is not None:
                z = np.zeros(2)
                twin.estimator.trace(z, z, z)
                twin.estimator.reset()
            if self.contact is not None:
                from ..detection.detectors import warm_up_force_onset
                warm_up_force_onset()
            twin.process(0, n, trace, log, np.zeros(L.N_STATE))
        except Exception:  # noqa: BLE001 - the real run reports any real problem
            pass

    @property
    def active(self) -> bool:
        return any(x is not None for x in (self.estimator, self.contact, self.deformation))

    def process(self, i0: int, n: int, trace: np.ndarray, log: np.ndarray, s: np.ndarray,
                row_base: int = 0):
        """Run the estimator and detectors on one block and update ``log`` rows and ``s``;
        ``log[0]`` is global row ``row_base`` (the driver may stream the log block by block).

        Parameters
        ----------
        i0 : int
            First step of the block.
        n : int
            Steps in the block.
        trace : ndarray
            The kernel's full-rate trace of the block.
        log : ndarray
            Log rows of the block, updated.
        s : ndarray
            The loop's state, updated.
        row_base : int
            Global row of ``log[0]``.
        """
        t = trace[:, L.TR_TIME]
        x_meas = trace[:, L.TR_X_SLAVE_MEASURED]
        v = trace[:, L.TR_V_SLAVE_PD]
        f = trace[:, L.TR_F_SLAVE_RFOB]
        if self.contact is not None:
            self.contact.process(t, x_meas, trace[:, L.TR_A_SLAVE_PD], f)
            if s[L.S_TRIGGER] == 0.0:
                self._history.append(np.column_stack((t, f, x_meas)))
                self._history_rows += n
                if self._history_rows > 2 * self._history_limit:
                    tail = np.vstack(self._history)[-self._history_limit:]
                    self._history, self._history_rows = [tail], tail.shape[0]
                if self.contact.contact:
                    # declared now: the listing's profile starts from here (next block), the
                    # penetration is measured from the back-dated contact position
                    s[L.S_TRIGGER] = 1.0
                    s[L.S_TIME_C] = t[-1] + self.T
                    s[L.S_EX_ENV] = self._refine_contact()
        k_est = None
        if self.estimator is not None:
            if self.detected_reference:
                # measured from the contact position decided in this block (back-dated)
                delta = np.maximum(x_meas - s[L.S_EX_ENV], 0.0) if s[L.S_TRIGGER] != 0.0 \
                    else np.zeros(n)
            else:
                # the listing's penetration deltaX, as the in-kernel estimator sees it
                delta = trace[:, L.TR_PENETRATION]
            tr = self.estimator.trace(*self._delayed(delta, v), self._estimator_force(f, trace))
            self.final = tr
            k_est = tr.stiffness
            rows = np.arange((i0 + self.count - 1) // self.count * self.count, i0 + n,
                             self.count)
            if rows.size:
                k = rows - i0
                r = rows // self.count - row_base
                log[r, L.L_K_HAT] = tr.stiffness[k]
                log[r, L.L_LAMBDA_HAT] = tr.damping[k]
                log[r, L.L_N_HAT] = tr.exponent[k]
                log[r, L.L_F_HAT] = tr.f_hat[k]
                log[r, L.L_F_ERROR] = tr.error[k]
                log[r, L.L_BETA] = tr.beta[k]
                log[r, L.L_PENETRATION] = delta[k]
        if self.deformation is not None:
            rows_k = trace[:, L.TR_K_HAT] if k_est is None else k_est
            valid = trace[:, L.TR_CONTACT] != 0.0
            res = self.deformation.process(t, x_meas, f, rows_k, valid)
            self.events.extend(res.events)
            when = []
            if self._cm_on in ("deformation", "both") and res.trigger.any():
                when.append(float(t[np.argmax(res.trigger)]))
            if self._cm_on in ("rupture", "both"):
                when += [e["reported_time"] for e in res.events if e["type"] == "rupture"]
            if when and self.p[L.P_COUNTERMEASURE] != 0 \
                    and self.p[L.P_COUNTERMEASURE_ACTIVE] == 0.0:
                self.p[L.P_COUNTERMEASURE_ACTIVE] = 1.0
                self.countermeasure_time = min(when)

    def summarize(self, summary: dict, state: np.ndarray) -> None:
        """Complete a run's summary with the estimator's final values and the detectors.

        Parameters
        ----------
        summary : dict
            The run's summary, completed in place.
        state : ndarray
            The loop's final state.
        """
        if self.estimator is not None and self.final is not None:
            tr = self.final
            summary["estimate"] = {"stiffness": finite_or_none(tr.stiffness[-1]),
                                   "damping": finite_or_none(tr.damping[-1]),
                                   "exponent": finite_or_none(tr.exponent[-1])}
            summary["estimator"]["final_force_error"] = finite_or_none(tr.error[-1])
            summary["estimator"]["final_beta"] = finite_or_none(tr.beta[-1])
            # sigma^2 P of the final estimate (an approximation under forgetting; None where
            # the estimator has no covariance)
            summary["estimator"]["std"] = {k: finite_or_none(v)
                                           for k, v in self.estimator.std.items()}
            summary["estimator"]["rejected_samples"] = self.estimator.rejected
            # a parameter that ends on a bound of the estimator is not an estimate (issue 24)
            clamped = list(getattr(self.estimator, "clamped", ()))
            summary["estimator"]["clamped"] = clamped
            for name in clamped:
                summary.setdefault("warnings", []).append(
                    f"the estimated {name} ends on a bound of the estimator (its reported value "
                    "is the bound, not an estimate)")
        if self.contact is not None:
            c = self.contact.summary(true_position=self.sc.environment.position)
            summary["contact"] = {k: finite_or_none(v) if isinstance(v, float) else v
                                  for k, v in c.items()}
            if self.contact_refined is not None:
                summary["contact"]["window_time"] = summary["contact"]["time"]
                summary["contact"]["time"], summary["contact"]["position"] = self.contact_refined
                summary["contact"]["position_error"] = (self.contact_refined[1]
                                                        - self.sc.environment.position)
            summary["contact"]["declared_time"] = finite_or_none(state[L.S_TIME_C]) \
                if state[L.S_TRIGGER] != 0.0 else None
        if self.deformation is not None:
            summary["events"] = list(self.events)
            summary["countermeasure"] = {"mode": self.sc.deformation.countermeasure,
                                         "time": self.countermeasure_time}
            summary["deformation"] = {
                "elastic_stiffness": finite_or_none(self.deformation.reference)}

