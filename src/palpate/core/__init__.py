"""numba kernels on raw float64 scalars and arrays in SI units.

Nothing here imports configuration objects, plotting or the command line; kernels return
status flags rather than raising.  Every kernel is compiled with ``fastmath=False`` so that
results are reproducible bit for bit against the C reference of the thesis' Appendix A.
"""
