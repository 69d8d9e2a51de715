"""numba for the kernels: its cache folder set before it is imported, the options of every
kernel, and the package's stale cache dropped before any kernel loads (:mod:`.cache`)."""
from __future__ import annotations

import os

from .cache import default_cache_dir, drop_stale_cache

if not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = str(default_cache_dir())

import numba
from numba import njit

if not numba.config.CACHE_DIR:  # numba read its config before NUMBA_CACHE_DIR was set: give it the folder now
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

__all__ = ["JIT", "JIT_INLINE", "njit", "numba"]

#: numba options of every kernel of the compiled backend.
JIT = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")
#: The same for the small per-chain and solve kernels called several times per step: inlined by numba
#: (LLVM does not inline across numba's per-function modules).
JIT_INLINE = dict(JIT, inline="always")

drop_stale_cache()
