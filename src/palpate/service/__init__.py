"""The UDP estimation service beside a real controller (``palpate serve``, docs/serve.md).

* :mod:`.server` -- the server and its per-sender pipelines (kernel:
  :mod:`palpate.core.service.server`);
* :mod:`.client` -- the Python client and the wire format of docs/contracts.md §10.
"""
from __future__ import annotations

from .._lazy import lazy_exports

__all__ = ["Server", "StreamPipeline", "estimator_for", "DEFAULT_HOST", "DEFAULT_PORT",
           "EstimatorClient", "Reply", "encode_request", "decode_reply"]

__getattr__, __dir__ = lazy_exports(__name__, {
    **dict.fromkeys(["Server", "StreamPipeline", "estimator_for", "DEFAULT_HOST",
                     "DEFAULT_PORT"], "server"),
    **dict.fromkeys(["EstimatorClient", "Reply", "encode_request", "decode_reply"], "client")})
