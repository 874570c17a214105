r"""Environment models (thesis ch. 3 and 6) and their energy analysis.

Three frozen dataclasses give the contact force ``F`` (N, compressive, >= 0; docs/contracts.md)
as a function of the penetration ``delta = x_slave - x_env`` (m) and its rate ``delta_dot``
(m/s):

* :class:`KelvinVoigt` — spring K parallel to damper D (3.5): ``F = K delta + D delta_dot``;
* :class:`HuntCrossley` — depth-dependent damping (3.8): ``F = k delta^n + lambda delta^n
  delta_dot``;
* :class:`ElastoPlastic` — elastic (KV or HC) up to yield, linear hardening, permanent set,
  rupture with softening (figures 1.7, 1.8, 6.1).  History dependent: its kernel is
  :func:`palpate.core.models.elastoplastic.elastoplastic_force`.

All forces are zero for ``delta < 0``.  The tensile part (``F < 0`` while the surface is still
penetrated and retracting fast: KV whenever ``K delta + D delta_dot < 0``, HC when
``delta_dot < -k/lambda``) is **clipped to zero by default** (``clip=True``) because a passive
surface cannot pull; ``clip=False`` returns the raw piecewise laws (3.5)/(3.8), which is what the
energy balance (3.6, with its tensile area H3) and the restitution formula (3.7) assume.

Energy analysis (§3.3-3.5) works for any model and trajectory: :func:`power_flow` (3.4),
:func:`energy_analysis` (H1, H2, H3, dissipated energy 3.6 / 3.10, loop area),
:func:`hysteresis_loop`, restitution from closed forms (:meth:`KelvinVoigt.restitution` 3.7,
:meth:`HuntCrossley.restitution` 3.11) and from a simulated impact (:func:`simulate_impact`).
scipy is imported lazily inside the functions that need it.

Modules: :mod:`.laws` (KV, HC), :mod:`.elastoplastic`, :mod:`.energy`, :mod:`.impact`.
"""
from __future__ import annotations

from .elastoplastic import MODELS, ElastoPlastic
from .energy import EnergyAnalysis, energy_analysis, hysteresis_loop, power_flow
from .impact import Impact, restitution_coefficient, simulate_impact
from .laws import HuntCrossley, KelvinVoigt

__all__ = [
    "KelvinVoigt", "HuntCrossley", "ElastoPlastic", "MODELS",
    "power_flow", "hysteresis_loop", "energy_analysis", "EnergyAnalysis",
    "simulate_impact", "Impact", "restitution_coefficient",
]
