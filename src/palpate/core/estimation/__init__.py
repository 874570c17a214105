"""Kernels of :mod:`palpate.estimation`: the recursive estimators (:mod:`.recursive`) and the
profile least squares (:mod:`.profile_ls`)."""
