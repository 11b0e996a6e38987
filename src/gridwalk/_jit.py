"""Loops written once in plain Python over numpy arrays, compiled by numba on first use.

The uncompiled function stays the reference the compiled one is tested against. numba is imported only here
and only when a compiled loop is first needed (0.25 s to import; compiled code is cached on disk)."""

from __future__ import annotations

import types

_cache: dict = {}


def rebind(fn, names: dict):
    """A copy of fn whose global names `names` point at other (compiled) functions."""
    g = dict(fn.__globals__)
    g.update(names)
    new = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__module__, new.__qualname__ = fn.__module__, fn.__qualname__
    return new


def _numba():
    """numba, imported without its probe of scipy's BLAS. numba.np.arraymath imports scipy.linalg when scipy is
    installed (0.2-0.4 s: as long as the whole paper-map run) only to know whether np.dot and friends can be
    compiled; gridwalk's loops use no linear algebra. Hiding scipy.linalg during that one import makes the probe
    answer "no BLAS" at once; where scipy.linalg is loaded already, nothing is hidden."""
    import sys

    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        import numba

        return numba
    sys.modules["scipy.linalg"] = None  # `import scipy.linalg...` now raises ImportError
    try:
        import numba
        import numba.np.arraymath  # noqa: F401  (the probe runs here)
    finally:
        if "scipy.linalg" in sys.modules and sys.modules["scipy.linalg"] is None:
            del sys.modules["scipy.linalg"]
    return numba


def compiled(fn, helpers: tuple = ()):
    """numba-compiled fn; `helpers` are the plain functions fn calls, compiled first (in order, each seeing
    the ones before it)."""
    key = (fn, helpers)
    if key not in _cache:
        numba = _numba()
        jit = numba.njit(cache=True, nogil=True)
        done: dict = {}
        for h in helpers:
            done[h.__name__] = jit(rebind(h, done))
        _cache[key] = jit(rebind(fn, done))
    return _cache[key]
