"""Contact detection (thesis ch. 5) and deformation / rupture detection (ch. 6).

* :mod:`.detectors` -- the threshold and dither + Goertzel contact detectors, the deformation
  detector and the force-onset search (kernels: :mod:`palpate.core.detection`);
* :mod:`.transfer` -- dither-to-acceleration transfer functions (§5.2, eq. 5.2).
"""
from __future__ import annotations

from .._lazy import lazy_exports

_DETECTORS = ["goertzel", "sliding_goertzel", "ThresholdContactDetector",
              "DitherContactDetector", "DeformationDetector", "ContactResult",
              "DeformationResult", "CONTACT_DETECTORS", "force_onset"]
_TRANSFER = ["dither_transfer", "frequency_response", "attenuation", "choose_dither_frequency"]
__all__ = [*_DETECTORS, *_TRANSFER]

__getattr__, __dir__ = lazy_exports(__name__, {**dict.fromkeys(_DETECTORS, "detectors"),
                                               **dict.fromkeys(_TRANSFER, "transfer")},
                                    rest="detectors")
