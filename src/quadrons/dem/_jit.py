"""One kernel source, two compilations: a parallel one (``numba.prange`` over fixed blocks) and a serial one.

With one thread a ``parallel=True`` function still pays for its thread-pool launch and loses some of LLVM's
optimisations of the loop body (the block loop is outlined into a separate function): about 5-10 % of a DEM step
at N = 20,000 on one core. The engine therefore keeps a serial twin of each hot kernel, compiled from the very same
Python source with ``parallel=False`` (``prange`` is then ``range``), and uses it when numba runs one thread. The
twins do the same arithmetic in the same order, so they give the same bits (tested through the thread-count test).

The serial twin gets its own ``__name__``/``__qualname__``, hence its own entry in numba's on-disk cache (the cache
is keyed by the function's qualified name, not by its compile options).

Also here: :func:`slot_class`, the Python-side view of a list of kernel slots (module-level ints, which numba
reads as compile-time constants).
"""

from __future__ import annotations

import types

from numba import njit

__all__ = ["parallel_and_serial", "renamed", "slot_class"]


def renamed(func, suffix: str, constants: dict | None = None):
    """A copy of the Python function ``func`` named ``<name>_<suffix>`` (so numba caches it under its own name),
    optionally seeing some module-level names rebound (``constants``: numba reads globals as compile-time
    constants, so a flag there selects code at compile time)."""
    scope = func.__globals__ if not constants else {**func.__globals__, **constants}
    name = f"{func.__name__}_{suffix}"
    twin = types.FunctionType(func.__code__, scope, name=name, argdefs=func.__defaults__, closure=func.__closure__)
    twin.__qualname__ = f"{func.__qualname__}_{suffix}"
    twin.__doc__ = func.__doc__
    twin.__module__ = func.__module__
    return twin


def parallel_and_serial(func, **options):
    """``(parallel, serial)`` numba dispatchers of ``func`` (``cache=True``, ``error_model="numpy"`` and any
    ``options``); the serial one is named ``<name>_serial``."""
    opts = {"cache": True, "error_model": "numpy", **options}
    return njit(parallel=True, **opts)(func), njit(**opts)(renamed(func, "serial"))


def slot_class(name: str, prefix: str, namespace: dict, doc: str, **extra) -> type:
    """A class named ``name`` whose attributes are the int slots ``<prefix>NAME`` of a module (``namespace``, its
    ``globals()``), each as ``NAME``, plus the attributes ``extra``.

    The module-level ints stay the one definition of the slots (the kernels read them, as compile-time constants;
    numba types no attribute of a plain class); the class is their view for the Python side, e.g. ``PRM.DT`` for
    ``PRM_DT``. Only plain ints count (no bool, no float): another constant that shares the prefix is left out.

    Parameters
    ----------
    name : str
        The class name.
    prefix : str
        The common prefix of the module's slot names, with its underscore (``"PRM_"``).
    namespace : dict
        The module's ``globals()``; ``__name__`` sets the class's ``__module__``.
    doc : str
        The class docstring.
    **extra
        Further class attributes (not slots).

    Returns
    -------
    type
        The class; its attributes are ints (and ``extra``).
    """
    attrs = {k[len(prefix):]: v for k, v in namespace.items() if k.startswith(prefix) and type(v) is int}
    return type(name, (), {"__doc__": doc, "__module__": namespace["__name__"], "__qualname__": name, **attrs,
                           **extra})
