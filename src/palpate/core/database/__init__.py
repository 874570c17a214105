"""Kernels of :mod:`palpate.database`: force-space matching (:mod:`.matching`) and the
master-only loop of a virtual reproduction (:mod:`.reproduction`)."""
