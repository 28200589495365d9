"""Compiled kernels: the project's only numba user, each kernel beside its reference.

The hot paths of the math are written here as plain loops over float
arrays, one module per domain: :mod:`~seds_drake.kernels.linalg` (small
dense linear algebra), :mod:`~seds_drake.kernels.chain` (the chain
dynamics), :mod:`~seds_drake.kernels.springs`,
:mod:`~seds_drake.kernels.kinematics` (TCP pose, Jacobian and its
derivatives), :mod:`~seds_drake.kernels.mapping` (the reference mapping),
:mod:`~seds_drake.kernels.seds`, :mod:`~seds_drake.kernels.speed_limit`,
:mod:`~seds_drake.kernels.modulation`, :mod:`~seds_drake.kernels.quatds`,
:mod:`~seds_drake.kernels.esp`, :mod:`~seds_drake.kernels.reaching` (one
control tick), :mod:`~seds_drake.kernels.regression` (a step of SEDS
training's EM) and :mod:`~seds_drake.kernels.chain_timing` (compiled loops
for the dynamics benchmark).  numba is a required dependency: the
compiled kernels are the production path.  The math modules call them and
keep their numpy implementations as the kernels' independent references,
which ``tests/test_kernels.py`` compares every kernel against.

:func:`jit` compiles a function with ``numba.njit(cache=True, nogil=True)``
and records the compiled dispatcher and the pure-Python function in
:data:`KERNELS`, so that a test can enumerate every kernel
(:func:`all_kernels`).  A compiled kernel looks up the kernels it calls
when it is compiled (at its first call), by their module-level names.

numba keys a cached kernel on the source of its own file, yet the cache
holds the machine code of the kernels it calls from other files too;
:func:`cache_keyed_on` adds those files to the key.
"""

from __future__ import annotations

import hashlib
import importlib
import pkgutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import ModuleType

import numba as _numba

__all__ = ["KERNELS", "Kernel", "all_kernels", "cache_keyed_on", "jit"]


@dataclass(frozen=True)
class Kernel:
    """One registered kernel.

    Attributes
    ----------
    name : str
        ``"<module>.<function>"``, e.g. ``"linalg.cholesky"``.
    compiled : callable
        The numba dispatcher.
    python : callable
        The pure-Python function it compiles (its reference where no
        independent implementation exists).
    """

    name: str
    compiled: Callable
    python: Callable


#: Every kernel of the modules imported so far, by name (:func:`all_kernels` imports them all).
KERNELS: dict[str, Kernel] = {}


def jit(function: Callable) -> Callable:
    """Compile ``function`` with ``njit(cache=True, nogil=True)`` and register it in KERNELS.

    Returns the compiled dispatcher.
    """
    compiled = _numba.njit(cache=True, nogil=True, error_model="numpy")(function)
    name = f"{function.__module__.rpartition('.')[2]}.{function.__name__}"
    KERNELS[name] = Kernel(name, compiled, function)
    return compiled


def all_kernels() -> dict[str, Kernel]:
    """Import every kernel module of this package and return :data:`KERNELS` (a copy)."""
    for info in pkgutil.iter_modules(__path__):
        importlib.import_module(f"{__name__}.{info.name}")
    return dict(KERNELS)


def source_digest(modules: Iterable[ModuleType]) -> str:
    """SHA-256 of the source files of ``modules``, in the order of their names."""
    digest = hashlib.sha256()
    for module in sorted(set(modules), key=lambda m: m.__name__):
        with open(module.__file__, "rb") as source:
            digest.update(source.read())
    return digest.hexdigest()


def cache_keyed_on(kernels: Iterable[Callable], *modules: ModuleType) -> None:
    """Make numba's on-disk cache of ``kernels`` go stale when a module in ``modules`` changes.

    This adds the modules' :func:`source_digest` to the source stamp numba
    compares, so that an edit there recompiles these kernels as well.  It
    uses numba's cache internals; where they differ, it does nothing.

    Parameters
    ----------
    kernels : iterable of numba dispatchers (``cache=True``)
    modules : the modules whose kernels ``kernels`` call
    """
    extra = source_digest(modules)
    for kernel in kernels:
        cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, extra)
