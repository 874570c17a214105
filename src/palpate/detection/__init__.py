"""Contact detection (thesis ch. 5) and deformation / rupture detection (ch. 6).

* :mod:`.detectors` -- the threshold and dither + Goertzel contact detectors, the deformation
  detector and the force-onset search (kernels: :mod:`palpate.core.detection`), defined in
  :mod:`.contact`, :mod:`.deformation`, :mod:`.onset` and :mod:`.spectral` (Goertzel);
* :mod:`.transfer` -- dither-to-acceleration transfer functions (§5.2, eq. 5.2).
"""
from __future__ import annotations

from .._lazy import lazy_exports

#: Public name -> the module that defines it (the names of :mod:`.detectors` before its split).
_DETECTORS = {"goertzel": "spectral", "sliding_goertzel": "spectral",
              "ThresholdContactDetector": "contact", "DitherContactDetector": "contact",
              "DeformationDetector": "deformation", "ContactResult": "contact",
              "DeformationResult": "deformation", "CONTACT_DETECTORS": "contact",
              "force_onset": "onset"}
_TRANSFER = ["dither_transfer", "frequency_response", "attenuation", "choose_dither_frequency"]
__all__ = [*_DETECTORS, *_TRANSFER]

__getattr__, __dir__ = lazy_exports(__name__, {**_DETECTORS,
                                               **dict.fromkeys(_TRANSFER, "transfer")},
                                    rest="detectors")
