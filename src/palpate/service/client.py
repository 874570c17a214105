"""Python client of the UDP estimation service (``palpate serve``, docs/contracts.md,
"Online estimation service").

>>> from palpate.service.client import EstimatorClient
>>> with EstimatorClient("127.0.0.1", 47800) as c:          # doctest: +SKIP
...     r = c.send(t, x, float("nan"), f)                    # one sample, or arrays of samples
...     if r.valid:
...         print(r.stiffness, r.damping, r.exponent)

A request is ``[1, sequence, t1, x1, v1, f1, ..., tm, xm, vm, fm]`` as little-endian float64
(1 <= m <= 256); the reply is the 13 float64 of :data:`palpate.core.service.server.REPLY_NAMES`.
The client numbers its datagrams: the first one (and the first after :meth:`EstimatorClient.reset`)
has sequence 0, which starts a new episode on the server.
"""
from __future__ import annotations

import math
import select
import socket
import time
from typing import NamedTuple

import numpy as np

__all__ = ["Reply", "EstimatorClient", "encode_request", "decode_reply", "DEFAULT_PORT"]

DEFAULT_PORT = 47800
MAX_SAMPLES = 256
_REPLY_BYTES = 13 * 8


class Reply(NamedTuple):
    """One reply of the server (docs/contracts.md, "Online estimation service").

    Attributes
    ----------
    version : int                 1
    sequence : int                sequence number of the request it answers
    status : int                  0 valid estimates; 1 no contact yet or not converged;
                                  2 the request was rejected (NaN/inf, time not increasing)
    t : float                     time of the last sample used (s)
    in_contact : bool             penetration > 0 at that sample
    contact_position : float      contact position (m), NaN before contact
    stiffness, damping, exponent : float
                                  k (N/m^n), D or λ (N s/m^(n+1)), n (1 for Kelvin-Voigt)
    force_estimate : float        the estimator's force prediction at its last update (N)
    std_stiffness, std_damping, std_exponent : float
                                  standard deviations of the three parameters (NaN unknown)
    """

    version: int
    sequence: int
    status: int
    t: float
    in_contact: bool
    contact_position: float
    stiffness: float
    damping: float
    exponent: float
    force_estimate: float
    std_stiffness: float
    std_damping: float
    std_exponent: float

    @property
    def valid(self) -> bool:
        """Whether the estimates are valid (status 0)."""
        return self.status == 0

    @property
    def parameters(self) -> dict:
        """``{"stiffness", "damping", "exponent"}``."""
        return {"stiffness": self.stiffness, "damping": self.damping,
                "exponent": self.exponent}


def decode_reply(data) -> Reply:
    """Reply from its 104 bytes (13 little-endian float64).

    Parameters
    ----------
    data : bytes
        The 104-byte reply.
    """
    a = np.frombuffer(data, dtype="<f8", count=13)
    v = a.tolist()
    return Reply(int(v[0]), int(v[1]), int(v[2]), v[3], bool(v[4]), *v[5:])


def encode_request(sequence: int, t, x, v, f) -> bytes:
    """Request datagram for samples ``t, x, v, f`` (scalars or equal-length arrays; ``v`` NaN
    lets the server derive the velocity).

    Parameters
    ----------
    sequence : int
        Sequence number of the datagram.
    t : float or array_like
        Sample time (s).
    x : float or array_like
        Position (m).
    v : float or array_like
        Velocity (m/s); NaN lets the server derive it.
    f : float or array_like
        Contact force (N).
    """
    t, x, v, f = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64).reshape(-1)
                                       for a in (t, x, v, f)))
    m = t.shape[0]
    if not 1 <= m <= MAX_SAMPLES:
        raise ValueError(f"a request holds 1..{MAX_SAMPLES} samples, got {m}")
    out = np.empty(2 + 4 * m, dtype="<f8")
    out[0] = 1.0
    out[1] = sequence
    body = out[2:].reshape(m, 4)
    body[:, 0], body[:, 1], body[:, 2], body[:, 3] = t, x, v, f
    return out.tobytes()


class EstimatorClient:
    """Stream samples to ``palpate serve`` and read its replies.

    Parameters
    ----------
    host, port : str, int
        Server address (default 127.0.0.1:47800).
    timeout : float
        Blocking mode: seconds to wait for the reply of each datagram before
        :class:`TimeoutError` (default 1 s).
    blocking : bool
        True (default): :meth:`send` waits for the reply to its last datagram.  False, for a
        control loop: :meth:`send` only transmits and returns the newest reply that has
        already arrived (or None); it never waits.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *,
                 timeout: float = 1.0, blocking: bool = True):
        self.address = (host, int(port))
        self.timeout = float(timeout)
        self.blocking = bool(blocking)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.connect(self.address)
        self._sock.setblocking(False)
        self._rbuf = bytearray(65536)
        self._seq = 0
        self.latest: Reply | None = None
        self.sent = 0
        self.received = 0

    # -- context manager ------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    # -- protocol ---------------------------------------------------------------------------
    @property
    def sequence(self) -> int:
        """Sequence number of the next datagram."""
        return self._seq

    def reset(self) -> None:
        """Start a new episode: the next datagram has sequence 0 (server state reset)."""
        self._seq = 0

    def send(self, t, x, v=math.nan, f=0.0) -> Reply | None:
        """Send samples (scalars or arrays; more than 256 are split into several datagrams).

        Blocking mode: returns the reply to the last datagram (raises :class:`TimeoutError`
        after ``timeout`` s).  Non-blocking mode: returns :attr:`latest`, the newest reply
        received so far (None before the first), without waiting.

        Parameters
        ----------
        t : float or array_like
            Sample time (s).
        x : float or array_like
            Position (m).
        v : float or array_like
            Velocity (m/s); NaN lets the server derive it.
        f : float or array_like
            Contact force (N).
        """
        t, x, v, f = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64).reshape(-1)
                                           for a in (t, x, v, f)))
        n = t.shape[0]
        if n == 0:
            raise ValueError("send needs at least one sample")
        last = None
        for i in range(0, n, MAX_SAMPLES):
            j = min(i + MAX_SAMPLES, n)
            last = self._seq
            self.send_datagram(encode_request(self._seq, t[i:j], x[i:j], v[i:j], f[i:j]))
            self._seq += 1
        if not self.blocking:
            self.poll()
            return self.latest
        return self.wait(last, self.timeout)

    def send_datagram(self, data: bytes) -> None:
        """Send one raw datagram (no sequence bookkeeping).

        Parameters
        ----------
        data : bytes
            The datagram.
        """
        self._sock.send(data)
        self.sent += 1

    def poll(self) -> Reply | None:
        """Read every reply already received, without waiting; returns the newest (or None)."""
        newest = None
        while True:
            try:
                n = self._sock.recv_into(self._rbuf)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP port unreachable: no server (yet)
                break
            if n == _REPLY_BYTES:
                newest = decode_reply(self._rbuf)
                self.received += 1
                if self.latest is None or newest.sequence >= self.latest.sequence \
                        or newest.sequence == 0:
                    self.latest = newest
        return newest

    def wait(self, sequence: int, timeout: float) -> Reply:
        """Wait up to ``timeout`` s for the reply to datagram ``sequence`` (returns at once if
        it is already :attr:`latest`).

        Parameters
        ----------
        sequence : int
            Sequence number of the datagram.
        timeout : float
            Seconds to wait.
        """
        if self.latest is not None and self.latest.sequence == sequence:
            return self.latest
        deadline = time.monotonic() + timeout
        while True:
            while True:
                try:
                    n = self._sock.recv_into(self._rbuf)
                except (BlockingIOError, InterruptedError):
                    break
                except ConnectionRefusedError:
                    raise ConnectionRefusedError(f"no server at {self.address[0]}:"
                                                 f"{self.address[1]}") from None
                if n == _REPLY_BYTES:
                    r = decode_reply(self._rbuf)
                    self.received += 1
                    self.latest = r
                    if r.sequence == sequence:
                        return r
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no reply from {self.address[0]}:{self.address[1]} to "
                                   f"datagram {sequence} within {timeout} s")
            select.select([self._sock], [], [], left)
