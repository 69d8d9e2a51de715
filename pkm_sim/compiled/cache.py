"""numba's on-disk cache of the compiled kernels: its folder and the fingerprint of the sources.

The cache lives outside the source tree: ``$NUMBA_CACHE_DIR`` if set, else ``<venv>/var/numba-cache``
in a writable virtual environment, else ``$XDG_CACHE_HOME/pkm_sim/numba`` (default
``~/.cache/pkm_sim/numba``).  numba checks a cached kernel against the time stamp of its own file
only, but kernels inline kernels of other modules and the offsets of :mod:`pkm_sim.compiled.layout`:
:func:`drop_stale_cache` compares a fingerprint of all of them with the one the cache was written
with.  Reading this module needs no numba.
"""
from __future__ import annotations

import os
import sys
import zlib
from pathlib import Path

from .layout import LAYOUT_FINGERPRINT

__all__ = ["default_cache_dir", "cache_dir", "backend_fingerprint", "package_cache_dir", "drop_stale_cache"]


def default_cache_dir() -> Path:
    """Folder for numba's on-disk cache, never inside the source tree."""
    if sys.prefix != sys.base_prefix and os.access(sys.prefix, os.W_OK):
        return Path(sys.prefix) / "var" / "numba-cache"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "pkm_sim" / "numba"


def cache_dir() -> Path:
    """The folder of numba's on-disk cache used by the kernels."""
    import numba

    return Path(numba.config.CACHE_DIR or os.environ["NUMBA_CACHE_DIR"])


def backend_fingerprint() -> str:
    """crc32 (hex) of the compiled backend's sources (every module of :mod:`pkm_sim.compiled`) and
    of the workspace offsets (:data:`pkm_sim.compiled.layout.LAYOUT_FINGERPRINT`)."""
    h = zlib.crc32(str(LAYOUT_FINGERPRINT).encode())
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h = zlib.crc32(path.read_bytes(), h)
    return f"{h:08x}"


def package_cache_dir() -> Path:
    """The folder of numba's cache files of the kernels of :mod:`pkm_sim.compiled` (numba's own naming)."""
    from numba.core.caching import _CacheLocator

    return cache_dir() / _CacheLocator.get_suitable_cache_subpath(__file__)


def drop_stale_cache() -> None:
    """Remove the package's cached kernels if they were compiled from other sources.

    The fingerprint the cache was written with is kept beside it; when it differs from
    :func:`backend_fingerprint`, the cache files go, and so do the kernels already loaded.
    """
    folder = package_cache_dir()
    stamp = folder / "backend.fingerprint"
    now = backend_fingerprint()
    try:
        if stamp.read_text() == now:
            return
    except OSError:
        pass
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for f in folder.glob("*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.write_text(now)
    except OSError:  # a read-only cache: numba then compiles in memory
        return
    from numba.core.dispatcher import Dispatcher

    package = __name__.rpartition(".")[0]
    for name, module in list(sys.modules.items()):
        if module is not None and name.startswith(package + "."):
            for obj in list(vars(module).values()):
                if isinstance(obj, Dispatcher):
                    obj.recompile()  # drops entries already loaded in this process
