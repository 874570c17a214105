"""numba options shared by the kernels of :mod:`palpate.core`.

``fastmath`` stays off everywhere so that results are reproducible bit for bit against the C
listing of Appendix A.  ``_nrt=False`` (estimators): these kernels never allocate, and without
the reference-counting runtime the calls between small functions cost nothing (with it,
about 100 ns per sample of atomic increfs).
"""

#: Entry points and functions called once per block.
JIT = dict(cache=True, fastmath=False)
#: Small per-sample helpers: inlined at the numba-IR level into their callers.
INLINE = dict(JIT, inline="always")
#: Estimator kernels (no allocation: no reference-counting runtime).
JIT_NONRT = dict(JIT, _nrt=False)
INLINE_NONRT = dict(JIT_NONRT, inline="always")

#: The listing's value of pi (``#define PI 3.14159265358979323846``).
PI = 3.14159265358979323846

from .numba_cache import install as _install_cache_guard

_install_cache_guard()  # a damaged cache file is a cache miss, reported once
