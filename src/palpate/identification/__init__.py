"""Identification of an environment from a recording: ``palpate.identify(recording, ...)``.

* :mod:`.pipeline` -- :func:`identify`, in named steps: read, prepare, online pass,
  identifiability, summary;
* :mod:`.arguments` -- its arguments checked (errors name the parameter, ``model=``) and the
  recording read or built from arrays;
* :mod:`.preprocessing` -- force sign and tare, velocity, contact threshold;
* :mod:`.offline` -- the least-squares fits of the used samples, overall and per episode;
* :mod:`.streaming` -- the causal, chunking-invariant identifier of a sample stream
  (kernel: :mod:`palpate.core.identification.streaming`).
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["identify", "Identification", "IDENTIFIABILITY_LIMIT", "StreamingIdentifier"]

__getattr__, __dir__ = lazy_exports(__name__, {
    **dict.fromkeys(["identify", "Identification", "IDENTIFIABILITY_LIMIT"], "pipeline"),
    "StreamingIdentifier": "streaming"}, rest="pipeline")
