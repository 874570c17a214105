"""Streaming contact / deformation / rupture detection kernels (thesis chapters 5 and 6).

Every kernel is called once per block of loop samples (arrays in, arrays out) and keeps its
memory in float64 ``state`` (and ``ring``) arrays, so blocks can have any length, including 1.
Layouts are in :mod:`.layout`; :mod:`.params` builds the arrays.  Status is reported through
the ``out`` columns; kernels never raise.

* :mod:`.threshold` -- force threshold with arm time (5.1, Appendix A):
  ``threshold_detector_process(params, state, t, x, f, out) -> events``;
* :mod:`.dither` -- dither + Goertzel attenuation (5.2, 5.3):
  ``dither_detector_process(params, state, ring, t, x, a, f, out) -> samples processed``
  (it stops at a declared contact; ``onset_search`` / ``refine_onset`` then refine its onset);
* :mod:`.change_point` -- the least-squares "hinge" onset used to back-date a dither contact;
* :mod:`.deformation` -- stiffness drop (plastic deformation) and force collapse (rupture):
  ``deformation_detector_process(params, state, ring, t, x, f, k, valid, out) -> events``.
"""
from .change_point import hinge_change_point
from .deformation import deformation_detector_process
from .dither import dither_detector_process, onset_search, refine_onset
from .layout import *  # noqa: F401,F403  (slots and event codes)
from .params import (deformation_init, deformation_params, dither_init, dither_params,
    dither_ring_length, threshold_init, threshold_params)
from .threshold import threshold_crossed, threshold_detector_process
