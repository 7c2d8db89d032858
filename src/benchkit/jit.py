"""One source for benchkit's numerical physics, run compiled by numba or as plain Python.

The CVT map's lookup rules (``benchkit.maps.rules``), the simulator's component functions
(``benchkit.sim.physics``) and its time loop (``benchkit.sim.kernel``) are written once, as numba
``njit`` functions. :func:`plain` loads a second copy of those modules
with every decorator a no-op, so the very same source runs as plain Python: in the debugger, in
coverage, and in the tests that run every simulator check both ways (as pvlib runs ``spa.py``).
Setting the environment variable ``NUMBA_DISABLE_JIT=1`` makes numba itself run everything as
Python; :func:`plain` does the same for one call without touching the process' settings.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import threading
from pathlib import Path
from types import ModuleType

import numba
from numba import types
from numba.core import caching, cgutils
from numba.extending import intrinsic

#: the modules that form the kernel, in import order (each may import the ones before it)
KERNEL_MODULES = ("benchkit.maps.rules", "benchkit.sim.physics", "benchkit.sim.kernel")
_HERE = Path(__file__).resolve().parent
#: every source file whose code the compiled kernel contains
KERNEL_FILES = tuple(
    str(_HERE / f) for f in ("maps/rules.py", "sim/physics.py", "sim/kernel.py", "sim/kernel_inputs.py", "jit.py")
)


def _sources_digest() -> str:
    h = hashlib.sha256()
    for f in KERNEL_FILES:
        h.update(Path(f).read_bytes())
    return h.hexdigest()


_DIGEST = _sources_digest()


class _KernelStamp:
    """numba's cache checks only the defining file's time stamp, but the kernel inlines functions of
    the other kernel files: a change to ``physics.py`` alone would load a stale compiled loop. The
    stamp of benchkit's kernel functions also holds a digest of every kernel file."""

    def get_source_stamp(self):
        return (super().get_source_stamp(), _DIGEST)

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.abspath(py_file) not in KERNEL_FILES:
            return None
        return super().from_function(py_func, py_file)


class _UserProvided(_KernelStamp, caching.UserProvidedCacheLocator):
    pass


class _InTree(_KernelStamp, caching.InTreeCacheLocator):
    pass


class _UserWide(_KernelStamp, caching.UserWideCacheLocator):
    pass


if not any(issubclass(c, _KernelStamp) for c in caching.CacheImpl._locator_classes):
    caching.CacheImpl._locator_classes[:0] = [_UserProvided, _InTree, _UserWide]

_state = threading.local()


def _plain_now() -> bool:
    return getattr(_state, "plain", False) or bool(getattr(numba.config, "DISABLE_JIT", False))


def jit(fn=None, *, entry: bool = False, parallel: bool = False, inline: bool = False):
    """``numba.njit(error_model="numpy")``, or the function itself while a plain copy is being
    loaded (:func:`plain`) or numba's JIT is disabled.

    ``entry=True`` (what Python calls compiled: the time loop's ``run_variants``, the lookups'
    array loops) caches the compiled function on disk (``cache=True``). The component functions
    are not cached: they compile as part of the entry that calls them, where LLVM inlines them.
    A cached component is linked into its callers as machine code, which cannot be inlined, and
    each call then passes every table array by value: a time loop compiled against cached
    components ran at 1.7x the time of the same loop compiled with them. Python code calls a
    component's plain function (:func:`python`), the same source. ``inline=True`` (the small
    functions a component is built of: bisection, table cells, the map's rules): numba inlines
    them at its IR level, where LLVM would keep a call that copies the table arrays (the map
    lookup as four levels of calls took 1.9x the time of one function).
    """

    def deco(f):
        if _plain_now():
            return f
        opts = {"inline": "always"} if inline else {}
        return numba.njit(cache=entry, error_model="numpy", parallel=parallel, **opts)(f)

    return deco(fn) if fn is not None else deco


def python(f):
    """The plain Python function behind a kernel function (itself, where JIT is off)."""
    return getattr(f, "py_func", f)


@intrinsic
def _borrowed_intrinsic(typingctx, arr):
    """A view of ``arr`` that numba does not reference-count (no memory-info pointer).

    Every array handed to a compiled helper is counted up on the way in and down on the way
    out, with atomic instructions; the time loop hands over some forty arrays a step, and that
    counting took half of its time (perf). The tables live in the caller's arguments for the
    whole call, so views of them need no counting. Only for arrays that outlive every use of
    the view: never returned, stored in a container that leaves the call, or made of an array
    allocated in the same function.
    """
    if not isinstance(arr, types.Array):
        raise TypeError(f"borrowed takes an array, not {arr}")

    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        dst = context.make_array(sig.return_type)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()

    return arr(arr), codegen


def _identity(arr):
    """The plain-Python stand-in of the uncounted view: the array itself."""
    return arr


def borrowed():
    """The view function for the module being defined: the intrinsic when compiled, else identity."""
    return _identity if _plain_now() else _borrowed_intrinsic


_plain_lock = threading.Lock()
_plain_modules: dict[str, ModuleType] = {}


def plain(name: str = "benchkit.sim.kernel") -> ModuleType:
    """A copy of kernel module ``name`` whose functions are plain Python (the same source).

    The copies of :data:`KERNEL_MODULES` are loaded once, in order, each seeing the others'
    plain copies; the compiled modules in ``sys.modules`` are left as they were.
    """
    with _plain_lock:
        if not _plain_modules:
            saved: dict[str, ModuleType | None] = {m: sys.modules.get(m) for m in KERNEL_MODULES}
            _state.plain = True
            try:
                for m in KERNEL_MODULES:
                    spec = importlib.util.find_spec(m)
                    if spec is None or spec.loader is None:
                        raise ImportError(f"cannot find the kernel module {m}")
                    mod = importlib.util.module_from_spec(spec)
                    sys.modules[m] = mod  # so the next module's imports bind the plain copy
                    spec.loader.exec_module(mod)
                    _plain_modules[m] = mod
            except BaseException:
                _plain_modules.clear()
                raise
            finally:
                _state.plain = False
                for m, old in saved.items():
                    if old is None:
                        sys.modules.pop(m, None)
                    else:
                        sys.modules[m] = old
        return _plain_modules[name]
