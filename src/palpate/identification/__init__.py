"""Identification of an environment from a recording: ``palpate.identify(recording, ...)``.

* :mod:`.pipeline` -- :func:`identify`: units, sign and offset, velocity, episodes, the online
  estimate and the offline fit beside it;
* :mod:`.streaming` -- the causal, chunking-invariant identifier of a sample stream
  (kernel: :mod:`palpate.core.identification.streaming`).
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["identify", "Identification", "IDENTIFIABILITY_LIMIT", "StreamingIdentifier"]

__getattr__, __dir__ = lazy_exports(__name__, {
    **dict.fromkeys(["identify", "Identification", "IDENTIFIABILITY_LIMIT"], "pipeline"),
    "StreamingIdentifier": "streaming"}, rest="pipeline")
