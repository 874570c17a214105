"""Kernels of :mod:`palpate.service`: the estimation service's per-datagram step
(:mod:`.server`)."""
