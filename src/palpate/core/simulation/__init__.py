"""Kernels of :mod:`palpate.simulation`: the closed-loop block kernel (:mod:`.closed_loop`),
its slot layouts (:mod:`.layout`) and the fast kernel's arithmetic (:mod:`.arithmetic_fast`)."""
