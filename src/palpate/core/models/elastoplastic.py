"""Elasto-plastic environment force law with state (figures 1.7, 1.8, 6.1).

Model (force-penetration space, rate-independent plasticity with linear hardening)
------------------------------------------------------------------------------------
``delta`` is the penetration from the *original* surface (docs/contracts.md: delta = x - x_env);
the permanent set ``p`` lives only in ``state``.  With elastic deformation ``e = delta - p``:

* elastic trial (3.5 / 3.8 without damping): ``F_t = k * max(e, 0)**n`` (KV: n = 1);
* backbone (monotonic loading curve) ``B(delta)``:
  ``k delta**n`` for ``delta <= delta_y``;
  ``F_y + K_t (delta - delta_y)`` for ``delta_y < delta < delta_u`` (linear hardening, tangent
  stiffness ``K_t = hardening``);
  after rupture at ``delta_u``: ``F_res + (F_u - F_res) exp(-(delta - delta_u)/l_s)``
  (exponential softening over ``l_s = softening_length``; ``l_s = 0``: immediate collapse);
* spring force ``F_s = min(F_t, B(delta))``; when ``F_t > B`` the material flows: the state moves
to
  ``delta_max = delta``, ``F_max = B(delta)``, permanent set ``p = delta - (F_max/k)**(1/n)``
  (KV: ``p = delta_max - F_max/k``).  Unloading and reloading are elastic from ``p`` with the
  elastic law, so after release the surface stays at ``x_env + p``;
* damping acts only while ``e > 0``: KV ``D * delta_dot``, HC ``lambda * e**n * delta_dot``;
* the total is clipped to ``F >= 0`` (compressive contact force only, docs/contracts.md).

Rupture is reached when ``delta >= delta_u`` on the backbone; an ultimate force ``F_u`` is
converted to a depth by the parameter builder, ``delta_u = delta_y + (F_u - F_y)/K_t``.

Layouts (float64 arrays)
------------------------
params[EP_NPARAMS]:
  EP_STIFFNESS (k, N/m**n), EP_DAMPING (D, N s/m for KV; lambda, N s/m**(n+1) for HC),
  EP_EXPONENT (n; 1 for KV), EP_HC (0.0 KV damping D*delta_dot, 1.0 HC damping),
  EP_YIELD_DEPTH (delta_y, m), EP_YIELD_FORCE (F_y = k delta_y**n, N),
  EP_HARDENING (K_t, N/m), EP_ULTIMATE_DEPTH (delta_u, m; inf: no rupture),
  EP_RESIDUAL_FORCE (F_res, N), EP_SOFTENING_LENGTH (l_s, m)
state[EP_NSTATE] (zeros to start):
  EP_S_SET (permanent set p, m), EP_S_DMAX (max penetration delta_max, m),
  EP_S_FMAX (spring force at delta_max, N), EP_S_RUPTURED (0/1), EP_S_YIELDED (0/1),
  EP_S_FRUPT (backbone force at rupture, N)

Build ``params`` with :func:`palpate.models.ElastoPlastic` (``.params()``) or
:func:`make_params` here (no validation; the public class validates).
"""
from __future__ import annotations

import math

import numpy as np
import numba as nb

from ..jit import JIT
from .laws import hunt_crossley_terms, kelvin_voigt_terms

#: Parameters of the law.
PARAM_NAMES = ("stiffness", "damping", "exponent", "hc", "yield_depth", "yield_force",
               "hardening", "ultimate_depth", "residual_force", "softening_length")
# --- generated: slots PARAM_NAMES EP_ EP_NPARAMS ---
EP_STIFFNESS = 0
EP_DAMPING = 1
EP_EXPONENT = 2
EP_HC = 3
EP_YIELD_DEPTH = 4
EP_YIELD_FORCE = 5
EP_HARDENING = 6
EP_ULTIMATE_DEPTH = 7
EP_RESIDUAL_FORCE = 8
EP_SOFTENING_LENGTH = 9
EP_NPARAMS = 10
# --- end generated ---

#: State of the material (zeros: virgin).
STATE_NAMES = ("set", "dmax", "fmax", "ruptured", "yielded", "frupt")
# --- generated: slots STATE_NAMES EP_S_ EP_NSTATE ---
EP_S_SET = 0
EP_S_DMAX = 1
EP_S_FMAX = 2
EP_S_RUPTURED = 3
EP_S_YIELDED = 4
EP_S_FRUPT = 5
EP_NSTATE = 6
# --- end generated ---


def make_params(stiffness, damping, exponent=1.0, hunt_crossley=False, yield_depth=np.inf,
                hardening=0.0, ultimate_depth=np.inf, residual_force=0.0,
                softening_length=0.0):
    """Pack the parameter array (no validation; see :class:`palpate.models.ElastoPlastic`)."""
    p = np.zeros(EP_NPARAMS)
    p[EP_STIFFNESS] = stiffness
    p[EP_DAMPING] = damping
    p[EP_EXPONENT] = exponent
    p[EP_HC] = 1.0 if hunt_crossley else 0.0
    p[EP_YIELD_DEPTH] = yield_depth
    p[EP_YIELD_FORCE] = stiffness * yield_depth ** exponent if np.isfinite(yield_depth) else np.inf
    p[EP_HARDENING] = hardening
    p[EP_ULTIMATE_DEPTH] = ultimate_depth
    p[EP_RESIDUAL_FORCE] = residual_force
    p[EP_SOFTENING_LENGTH] = softening_length
    return p


def make_state():
    """Fresh state array (virgin material)."""
    return np.zeros(EP_NSTATE)


@nb.njit(**JIT)
def _elastic(k, n, e):
    """Spring force of the elastic law, ``k e^n`` (KV: n = 1), 0 for ``e <= 0``."""
    if e <= 0.0:
        return 0.0
    return hunt_crossley_terms(k, 0.0, n, e, 0.0, math.log(e))[0]


@nb.njit(**JIT)
def _backbone(params, state, delta):
    """Backbone force B(delta) for the current rupture status."""
    k = params[EP_STIFFNESS]
    n = params[EP_EXPONENT]
    if state[EP_S_RUPTURED] != 0.0:
        fr = params[EP_RESIDUAL_FORCE]
        ls = params[EP_SOFTENING_LENGTH]
        du = params[EP_ULTIMATE_DEPTH]
        if ls <= 0.0:
            return fr
        return fr + (state[EP_S_FRUPT] - fr) * np.exp(-(delta - du) / ls)
    dy = params[EP_YIELD_DEPTH]
    if delta <= dy:
        return _elastic(k, n, delta)
    return params[EP_YIELD_FORCE] + params[EP_HARDENING] * (delta - dy)


@nb.njit(**JIT)
def elastoplastic_force(params, state, delta, delta_dot):
    """Contact force (N, >= 0) of the elasto-plastic environment; updates ``state`` in place.

    Parameters
    ----------
    params : float64[EP_NPARAMS]
    state : float64[EP_NSTATE]
    delta : float   penetration from the original surface, m (may be negative: no contact)
    delta_dot : float  penetration rate, m/s
    """
    k = params[EP_STIFFNESS]
    n = params[EP_EXPONENT]
    # rupture check on the hardening branch
    if state[EP_S_RUPTURED] == 0.0 and delta >= params[EP_ULTIMATE_DEPTH]:
        du = params[EP_ULTIMATE_DEPTH]
        state[EP_S_FRUPT] = _backbone(params, state, du)
        state[EP_S_RUPTURED] = 1.0
    p = state[EP_S_SET]
    e = delta - p
    ft = _elastic(k, n, e)
    b = _backbone(params, state, delta)
    if ft > b and (delta > params[EP_YIELD_DEPTH] or state[EP_S_RUPTURED] != 0.0):
        # plastic flow: move the permanent set so that the elastic law passes through (delta, b)
        if b > 0.0:
            if n == 1.0:
                e = b / k
            else:
                e = (b / k) ** (1.0 / n)
        else:
            e = 0.0
        p = delta - e
        state[EP_S_SET] = p
        state[EP_S_DMAX] = delta
        state[EP_S_FMAX] = b
        state[EP_S_YIELDED] = 1.0
        fs = b
    else:
        fs = ft
        if delta > state[EP_S_DMAX]:
            state[EP_S_DMAX] = delta
            state[EP_S_FMAX] = ft
    if e <= 0.0:
        return 0.0
    if params[EP_HC] != 0.0:
        fd = hunt_crossley_terms(k, params[EP_DAMPING], n, e, delta_dot, math.log(e))[1]
    else:
        fd = kelvin_voigt_terms(k, params[EP_DAMPING], e, delta_dot)[1]
    f = fs + fd
    if f < 0.0:
        return 0.0
    return f


@nb.njit(**JIT)
def elastoplastic_force_many(params, state, delta, delta_dot, out):
    """Apply :func:`elastoplastic_force` along a trajectory (arrays in, ``out`` filled)."""
    for i in range(delta.shape[0]):
        out[i] = elastoplastic_force(params, state, delta[i], delta_dot[i])
