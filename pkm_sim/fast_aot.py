"""Ahead-of-time build of the stepper's kernels: a start without numba's JIT.

numba's on-disk cache makes a second run skip compilation, but loading it still imports
numba and initialises LLVM and numba's compiler, about 0.7 s on the reference machine.
:func:`build` compiles the three kernels a :class:`pkm_sim.fast_stepper.FastStepper`
calls (``step_kernel``, ``step_out_kernel``, ``load_kernel`` of :mod:`pkm_sim.fast`, with the
signatures of :func:`pkm_sim.fast.jit_kernels`) and ``dense_terms`` (the controller's
feed-forward) into a plain CPython extension module with ``numba.pycc``; :func:`load` imports it in a few milliseconds, without numba.

The module lives beside numba's cache (``<cache>/aot``, see
:func:`pkm_sim.fast_layout.default_cache_dir`), never in the source tree.  Its name
carries a hash of the kernel sources, so an edited ``fast.py`` never runs stale code: the
stepper then falls back to the JIT until the next :func:`build` (``python -m
pkm_sim.fast`` builds both; ``make test`` and ``make demo`` run it).  It is compiled for
the generic x86-64 target, as portable as the venv.  ``PKM_SIM_AOT=0`` disables it.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import sysconfig
import time
from pathlib import Path
from types import ModuleType

from .fast_layout import default_cache_dir

__all__ = ["SIGNATURES", "aot_dir", "module_name", "module_path", "load", "build"]

_HERE = Path(__file__).resolve().parent
#: The sources whose code the module holds (a change in any one makes it stale).
_SOURCES = ("fast.py", "fast_layout.py", "fast_aot.py")

_V, _P = "f8[::1]", "f8[:, ::1]"
#: Exported name -> numba signature (those of :func:`pkm_sim.fast.jit_kernels`).
SIGNATURES: dict[str, str] = {
    "step_kernel": f"i8({_V}, {_V}, {_V})",
    "step_out_kernel": f"i8({_V}, {_V}, {_V}, {_P}, i8)",
    "load_kernel": f"i8({_V}, f8, {_V}, {_V}, {_V}, {_V}, {_V}, {_V}, f8, {_V}, b1, {_V}, {_V}, b1)",
    "dense_terms": f"none({_V}, {_V}, {_V}, {_P}, {_V}, {_P}, {_V}, {_V})",
}


def aot_dir() -> Path:
    """The folder of the built module: ``$NUMBA_CACHE_DIR/aot`` if set, else beside the default cache."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    return (Path(base) if base else default_cache_dir()) / "aot"


def module_name() -> str:
    """``pkm_fast_aot_<hash of the kernel sources and the Python version>``."""
    h = hashlib.sha256(sys.version.encode())
    for name in _SOURCES:
        h.update((_HERE / name).read_bytes())
    return f"pkm_fast_aot_{h.hexdigest()[:16]}"


def module_path(directory: Path | None = None) -> Path:
    """Where the module for the current sources is (or would be) built."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or importlib.machinery.EXTENSION_SUFFIXES[0]
    return (directory or aot_dir()) / (module_name() + suffix)


_LOADED: dict[str, ModuleType] = {}


def load() -> ModuleType | None:
    """The built module for the current sources, or None (not built, stale, or disabled by
    ``PKM_SIM_AOT=0``)."""
    if os.environ.get("PKM_SIM_AOT", "1") == "0":
        return None
    path = module_path()
    if str(path) in _LOADED:
        return _LOADED[str(path)]
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location(path.name.split(".")[0], path)
    if spec is None or spec.loader is None:
        return None
    try:
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    except ImportError:  # built for another Python or platform: the JIT takes over
        return None
    if not all(hasattr(mod, name) for name in SIGNATURES):
        return None
    _LOADED[str(path)] = mod
    return mod


def build(directory: Path | None = None, verbose: bool = False) -> Path:
    """Compile the kernels into the module for the current sources (about 30-60 s on 2
    cores); returns its path.  Older modules in the folder are removed.  Needs numba and a
    C compiler (numba.pycc); raises what they raise."""
    import warnings

    directory = Path(directory or aot_dir())
    directory.mkdir(parents=True, exist_ok=True)
    target = module_path(directory)
    if target.is_file():
        return target
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc's pending-deprecation notice
        from numba.pycc import CC

        from . import fast

        cc = CC(module_name())
        cc.output_dir = str(directory)
        cc.verbose = False
        for name, sig in SIGNATURES.items():
            cc.export(name, sig)(getattr(fast, name).py_func)
        tmp = directory / f".build-{os.getpid()}"
        tmp.mkdir(exist_ok=True)
        cc.output_dir = str(tmp)
        cc.compile()
    built = tmp / target.name
    os.replace(built, target)  # atomic: a concurrent load sees the old state or the whole module
    for p in tmp.iterdir():
        p.unlink()
    tmp.rmdir()
    for old in directory.glob("pkm_fast_aot_*"):
        if old != target:
            old.unlink(missing_ok=True)
    if verbose:
        print(f"pkm_sim.fast_aot: built {target.name} in {time.perf_counter() - t0:.1f} s")
    return target
