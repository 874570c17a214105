"""Contact detection (thesis ch. 5) and deformation / rupture detection (ch. 6).

Public classes over the streaming kernels of :mod:`palpate.core.detection`; each ``process``
call handles one block of loop samples (any length) and returns a result dataclass, and
``events`` accumulates the events as dicts.  All quantities in SI units, signs as
docs/contracts.md ("Units and signs").

* :class:`ThresholdContactDetector` — force threshold with arm time (§5.1, Appendix A).
* :class:`DitherContactDetector` — dither (5.1) + Goertzel (5.3) attenuation of the slave
  acceleration (§5.2), hysteresis, back-dated and change-point-refined onset.
* :class:`DeformationDetector` — stiffness-drop (plastic deformation) and force-collapse (rupture)
  detection on the online stiffness estimate (ch. 6).
* :func:`goertzel`, :func:`sliding_goertzel` — single-bin DFT per window / per sample.
* :func:`force_onset` — back-dating of a contact onset on the force.

The detectors live in :mod:`.contact`, :mod:`.deformation`, :mod:`.spectral` and
:mod:`.onset` (their parameter checks in :mod:`.validation`); this module answers for all of
their names.
"""
from __future__ import annotations

# names of this module before the split that it keeps (hence F401 is silenced)
import math  # noqa: F401
from dataclasses import dataclass, field  # noqa: F401

import numpy as np  # noqa: F401

from .contact import (CONTACT_DETECTORS, ContactResult, DitherContactDetector,
                      ThresholdContactDetector)
from .deformation import DeformationDetector, DeformationResult
from .onset import force_onset, warm_up_force_onset  # noqa: F401
from .spectral import goertzel, sliding_goertzel


__all__ = [
    "goertzel", "sliding_goertzel",
    "ThresholdContactDetector", "DitherContactDetector", "DeformationDetector",
    "ContactResult", "DeformationResult", "CONTACT_DETECTORS",
]
