"""The first steps of :func:`palpate.identify`: its arguments checked, and the recording read
(in a worker thread for a file) or built from arrays.

Errors name the Python parameter at fault as ``name=`` and list it in
:attr:`PalpateInputError.parameters <palpate.errors.PalpateInputError>`; the command line
shows its flags instead (:func:`palpate.cli.commands.common.flag_wording`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import PalpateInputError
from ..recordings.reader import Recording, read_recording
from .streaming import MODELS

__all__ = ["VELOCITY_METHODS", "FORCE_SIGNS", "check_arguments", "parse_range",
           "as_recording", "BackgroundRead"]

#: ``velocity_method=``: how the velocity is derived when no column gives it.
VELOCITY_METHODS = ("pseudo-derivative", "savitzky-golay")
#: ``force_sign=``: detect the force's sign per file, keep it or flip it.
FORCE_SIGNS = ("auto", "keep", "flip")


def check_arguments(*, model, env_position, contact, velocity_method, force_sign) -> None:
    """Check the choices of :func:`palpate.identify` before anything is read.

    Parameters
    ----------
    model : str
        A key of :data:`palpate.identification.streaming.MODELS` ("kv", "hc" ...).
    env_position : float or None
        Known environment position (m); exclusive with ``contact``.
    contact : "threshold" or None
    velocity_method : str
        One of :data:`VELOCITY_METHODS`.
    force_sign : str
        One of :data:`FORCE_SIGNS`.

    Raises
    ------
    PalpateInputError
        Naming the parameter (``model=`` ...) and what is allowed.
    """
    if model not in MODELS:
        raise PalpateInputError(f"unknown model={model!r}; allowed: kv, hc",
                                parameters=("model",))
    if env_position is not None and contact is not None:
        raise PalpateInputError("env_position= and contact= exclude each other: give the "
                                "known environment position or a contact detection method",
                                parameters=("env_position", "contact"))
    if contact not in (None, "threshold"):
        raise PalpateInputError(f"contact={contact!r}: allowed: threshold",
                                parameters=("contact",))
    if velocity_method not in VELOCITY_METHODS:
        raise PalpateInputError(f"velocity_method={velocity_method!r}: allowed: "
                                + ", ".join(VELOCITY_METHODS), parameters=("velocity_method",))
    if force_sign not in FORCE_SIGNS:
        raise PalpateInputError(f"force_sign={force_sign!r}: allowed: auto, keep, flip",
                                parameters=("force_sign",))


def parse_range(r) -> tuple[float, float] | None:
    """The penetration range ``range=`` of :func:`palpate.identify` as ``(DMIN, DMAX)`` (m).

    Parameters
    ----------
    r : str, pair of float or None
        ``"DMIN:DMAX"`` (either side may be empty: 0 and infinity), ``(DMIN, DMAX)``, or None
        (every penetration).

    Raises
    ------
    PalpateInputError
        Naming ``range=`` unless ``0 <= DMIN < DMAX``.
    """
    if r is None:
        return None
    if isinstance(r, str):
        lo, sep, hi = r.partition(":")
        try:
            r = (float(lo) if lo.strip() else 0.0, float(hi) if hi.strip() else math.inf)
        except ValueError:
            raise PalpateInputError(f"range={r!r}: expected DMIN:DMAX in m, e.g. 0:0.01",
                                    parameters=("range",)) from None
        if not sep:
            raise PalpateInputError(f"range={r!r}: expected DMIN:DMAX in m, e.g. 0:0.01",
                                    parameters=("range",))
    lo, hi = (float(a) for a in r)
    if not (0.0 <= lo < hi):
        raise PalpateInputError(f"range={lo}:{hi}: needs 0 <= DMIN < DMAX (m)",
                                parameters=("range",))
    return lo, hi


def as_recording(recording, time, position, force, velocity, position_scale, force_scale,
                 threads=True) -> Recording:
    """The :class:`~palpate.recordings.Recording` that :func:`palpate.identify` was given.

    Parameters
    ----------
    recording : str, Path, Recording, dict or tuple
        A file (read with :func:`~palpate.recordings.read_recording`; then ``time``,
        ``position`` and ``force`` are needed), a Recording (as it is), a dict with ``t``,
        ``x``, ``f`` (``v``) or a tuple ``(t, x, f[, v])`` of arrays in SI units.
    time, position, force, velocity : str, int or None
        Column specifications of a file.
    position_scale, force_scale : float
        Multiply the position (and velocity) and the force (not those of a Recording).
    threads : bool
        Parse a text file with pyarrow's thread pool.

    Raises
    ------
    PalpateInputError
        For a missing column (naming ``time=``, ``position=``, ``force=``) or an unreadable
        recording (:class:`~palpate.errors.RecordingError`).
    """
    if isinstance(recording, Recording):
        return recording
    if isinstance(recording, (str, Path)):
        missing = [n for n, c in (("time", time), ("position", position), ("force", force))
                   if c is None]
        if missing:
            raise PalpateInputError(f"{recording}: give the column of " + ", ".join(
                f"{m}=" for m in missing) + " (see 'palpate inspect')", parameters=missing)
        return read_recording(recording, time=time, position=position, force=force,
                              velocity=velocity, position_scale=position_scale,
                              force_scale=force_scale, threads=threads)
    if isinstance(recording, dict):
        r = recording
        return Recording.from_arrays(r["t"], np.asarray(r["x"]) * position_scale,
                                     np.asarray(r["f"]) * force_scale,
                                     None if r.get("v") is None else
                                     np.asarray(r["v"]) * position_scale)
    if isinstance(recording, (tuple, list)) and len(recording) in (3, 4):
        t, x, f = recording[:3]
        v = recording[3] if len(recording) == 4 else None
        return Recording.from_arrays(t, np.asarray(x, float) * position_scale,
                                     np.asarray(f, float) * force_scale,
                                     None if v is None else np.asarray(v, float) * position_scale)
    raise PalpateInputError("recording must be a path, a Recording, a dict with t, x, f (v) "
                            "or a tuple (t, x, f[, v])")


class BackgroundRead:
    """``func(*args)`` in a worker thread (a path) or at once (arrays, a Recording);
    :meth:`result` returns its value or raises its exception in the calling thread."""

    def __init__(self, func, *args):
        self._value = self._error = None
        if isinstance(args[0], (str, Path)):
            import threading
            self._thread = threading.Thread(target=self._run, args=(func, args), daemon=True,
                                            name="palpate-read")
            self._thread.start()
        else:
            self._thread = None
            self._run(func, args)

    def _run(self, func, args):
        try:
            self._value = func(*args)
        except BaseException as exc:  # re-raised by result() in the caller's thread
            self._error = exc

    def wait(self):
        """Until the read is done (its outcome is kept for :meth:`result`)."""
        if self._thread is not None:
            self._thread.join()

    def result(self):
        """The read's value, or its exception raised here."""
        self.wait()
        if self._error is not None:
            raise self._error
        return self._value
