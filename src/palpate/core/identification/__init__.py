"""Kernels of :mod:`palpate.identification`: the streaming identifier (:mod:`.streaming`)."""
