"""Recognition by matching: rank stored environments by how alike they push back.

Raw parameters are a poor yardstick: in a power law k and n trade off against each other, so
two specimens of one material can differ by 20 % in k and still give the same force.  The
distance therefore compares what the models *do*: the RMS difference of the two models' force
over the penetration and velocity range that they share, relative to the query's force scale,
with each point weighted by the inverse of the predicted-force variance that both covariances
give (points where either model is uncertain count less).  See
:mod:`palpate.core.database.matching` for the formula; docs/database.md explains the choice.
"""
from __future__ import annotations


import numpy as np

from ..core.database import matching as K
from .entries import PARAMETERS, Entry
from .._numbers import finite_or_none

__all__ = ["Matcher", "distance", "query_of"]

#: Penetration cells of the quadrature.
GRID = 12
#: Relative force floor ε of the weights: below 5 % of the query's force scale, a predicted
#: force's uncertainty does not change a point's weight.
EPS = 0.05
CODES = {"kelvin-voigt": 0, "hunt-crossley": 1}


def pack_cov(c) -> np.ndarray:
    c = np.asarray(c, dtype=float)
    c = np.where(np.isfinite(c), c, 0.0)
    return np.array([c[0, 0], c[0, 1], c[0, 2], c[1, 1], c[1, 2], c[2, 2]])


def _row(model, parameters, prange, vrange) -> np.ndarray:
    r = np.zeros(K.N_MATCH)
    r[K.MT_MODEL] = CODES[model]
    r[K.MT_K], r[K.MT_L], r[K.MT_N] = (float(parameters[p]) for p in PARAMETERS)
    if model == "kelvin-voigt":
        r[K.MT_N] = 1.0
    r[K.MT_D0], r[K.MT_D1] = float(prange[0]), float(prange[1])
    r[K.MT_V0], r[K.MT_V1] = float(min(vrange)), float(max(vrange))
    return r


def query_of(obj):
    """``(model, parameters, covariance, penetration_range, velocity_range)`` of an
    :class:`Entry`, an identification or a tuple of those five."""
    if isinstance(obj, Entry):
        return obj.model, obj.parameters, obj.covariance, obj.penetration_range, \
            obj.velocity_range
    if isinstance(obj, tuple):
        return obj
    from .entries import entry_from_identification
    e, _ = entry_from_identification(obj, name="query")
    return e.model, e.parameters, e.covariance, e.penetration_range, e.velocity_range


class Matcher:
    """Ranks stored entries by their force-space distance to an estimate.

    Built once from the entries (their parameters, covariances and ranges become packed
    arrays), it ranks in one kernel call per query, so it can follow an online estimate as it
    converges: call :meth:`update` with each new estimate and read :attr:`ranking`.

    Parameters
    ----------
    entries : list of Entry
    grid : int
        Penetration cells of the quadrature.
    eps : float
        Relative force floor of the weights.
    """

    def __init__(self, entries, grid: int = GRID, eps: float = EPS):
        self.entries = list(entries)
        self.grid = int(grid)
        self.eps = float(eps)
        E = len(self.entries)
        self.models = np.empty((E, K.N_MATCH))
        self.cov = np.empty((E, 6))
        for i, e in enumerate(self.entries):
            self.models[i] = _row(e.model, e.parameters, e.penetration_range, e.velocity_range)
            self.cov[i] = pack_cov(e.covariance)
        self.ids = np.array([e.id if e.id is not None else -1 for e in self.entries])
        self.names = [e.name for e in self.entries]
        self._out = np.empty((E, K.N_MATCH_OUT))
        self.ranking: list[dict] = []

    @classmethod
    def from_arrays(cls, models, cov, ids, names, grid=GRID, eps=EPS) -> "Matcher":
        """A matcher over packed arrays (``core.matching`` layout), e.g. for benchmarks.

        Parameters
        ----------
        models : ndarray
            Packed entry models (``core.matching`` layout).
        cov : ndarray
            Their covariances.
        ids : sequence of int
            Entry ids.
        names : sequence of str
            Entry names.
        grid : int
            Penetration cells of the quadrature.
        eps : float
            Relative force floor of the weights.
        """
        self = cls([], grid, eps)
        self.models = np.ascontiguousarray(models, dtype=float)
        self.cov = np.ascontiguousarray(cov, dtype=float)
        self.ids = np.asarray(ids)
        self.names = list(names)
        self._out = np.empty((len(self.ids), K.N_MATCH_OUT))
        return self

    def distances(self, model, parameters, covariance, penetration_range,
                  velocity_range) -> np.ndarray:
        """``(E, 3)`` array: distance, separation z and overlap to every entry.

        Parameters
        ----------
        model : str
            ``"kelvin-voigt"`` or ``"hunt-crossley"``.
        parameters : dict
            ``stiffness``, ``damping``, ``exponent`` of the estimate.
        covariance : array_like
            Their covariance, (3, 3).
        penetration_range : tuple of float
            Penetrations (m) the estimate covers ``(min, max)``.
        velocity_range : tuple of float
            Penetration rates (m/s) it covers ``(min, max)``.
        """
        p1 = float(penetration_range[1])
        if not p1 > float(penetration_range[0]):
            from ..errors import PalpateInputError
            raise PalpateInputError("cannot match: the estimate's penetration range "
                                    f"[{penetration_range[0]:g}, {p1:g}] m is empty")
        q = _row(model, parameters, penetration_range, velocity_range)
        K.match_distances(q, pack_cov(covariance), self.models, self.cov, self.grid,
                          self.eps, self._out)
        return self._out

    def rank(self, query, top: int | None = None) -> list[dict]:
        """Entries nearest first: ``[{"id", "name", "distance", "sigma", "overlap"}, ...]``.

        ``query`` is an :class:`Entry`, an identification, or a tuple ``(model, parameters,
        covariance, penetration_range, velocity_range)``.

        Parameters
        ----------
        query : Entry, Identification or tuple
            What to match (see above).
        top : int, optional
            Only the ``top`` nearest entries.
        """
        out = self.distances(*query_of(query))
        d = out[:, K.MO_DISTANCE]
        n = len(d) if top is None else min(int(top), len(d))
        if n <= 0:
            self.ranking = []
            return []
        idx = np.argpartition(d, n - 1)[:n] if n < len(d) else np.arange(len(d))
        idx = idx[np.argsort(d[idx], kind="stable")]
        self.ranking = [{"id": int(self.ids[i]), "name": self.names[i],
                         "distance": finite_or_none(d[i]),
                         "sigma": finite_or_none(out[i, K.MO_SIGMA]),
                         "overlap": finite_or_none(out[i, K.MO_OVERLAP])} for i in idx]
        return self.ranking

    def update(self, parameters, covariance, penetration_range, velocity_range,
               model: str = "hunt-crossley", top: int | None = None) -> list[dict]:
        """Re-rank for a new estimate (e.g. each block of an online estimator).

        Parameters
        ----------
        parameters : dict
            ``stiffness``, ``damping``, ``exponent`` of the estimate.
        covariance : array_like
            Their covariance, (3, 3).
        penetration_range : tuple of float
            Penetrations (m) the estimate covers ``(min, max)``.
        velocity_range : tuple of float
            Penetration rates (m/s) it covers ``(min, max)``.
        model : str
            ``"kelvin-voigt"`` or ``"hunt-crossley"``.
        top : int, optional
            Only the ``top`` nearest entries.
        """
        return self.rank((model, parameters, covariance, penetration_range, velocity_range),
                         top=top)


def distance(a, b, grid: int = GRID, eps: float = EPS) -> float:
    """The distance of entry (or identification) ``b`` to query ``a``.

    Parameters
    ----------
    a : Entry or Identification
        The query.
    b : Entry or Identification
        The entry compared with it.
    grid : int
        Penetration cells of the quadrature.
    eps : float
        Relative force floor of the weights.
    """
    m = Matcher([b] if isinstance(b, Entry) else [], grid, eps)
    if not isinstance(b, Entry):
        from .entries import entry_from_identification
        m = Matcher([entry_from_identification(b, name="b")[0]], grid, eps)
    return float(m.distances(*query_of(a))[0, K.MO_DISTANCE])


def gap(ranking: list[dict]) -> float | None:
    """Distance of the second entry minus that of the first (how clearly the first wins).

    Parameters
    ----------
    ranking : list of dict
        The result of :meth:`Matcher.rank`.
    """
    if len(ranking) < 2 or ranking[0]["distance"] is None or ranking[1]["distance"] is None:
        return None
    return ranking[1]["distance"] - ranking[0]["distance"]
