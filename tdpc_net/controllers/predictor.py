"""k-step-ahead ARX force predictor with saturation (Sections III-A, III-B).

From the newest measured slot ``j0`` the ARX(3,3) model of eq. (9), with the
current θ, is run forward over the known inputs ``v_sd(j0 … n−1)`` to give
f̂_s(n), the force the slave will meet when it applies the packet being sent
now (docs/design.md §1.2–1.3).  The horizon ``k = n − j0`` is whatever the echoed
indices say: (Tf + Tb)/ΔT under constant delays.

The recursion is a linear filter with initial conditions, so it runs in C
(direct form II transposed) rather than a Python loop; :func:`predict_plain` is
the plain recursion it must equal.  The filter is scipy's own C routine behind
``scipy.signal.lfilter``, called directly where it exists: the public wrapper's
argument handling costs more than filtering 500 samples.  Where a scipy
release moves it, the public ``lfilter`` is used, with the same result.
"""

from __future__ import annotations

from functools import cache
from types import ModuleType
from typing import Callable

import numpy as np

from ..history import SlotHistory


@cache
def linear_filter() -> Callable:
    """scipy's filter ``f(b, a, x, axis, zi)``, loaded with the first predictor (a command that only
    checks its input should not pay for it; a timed run calls this first).  The C core itself where
    it exists: no wrapper in the tick."""
    try:  # the C core of lfilter: same algorithm, without the wrapper's overhead
        return _sigtools()._linear_filter
    except (ImportError, AttributeError):  # pragma: no cover - depends on the scipy release
        from scipy.signal import lfilter
        return lambda b, a, x, axis, zi: lfilter(b, a, x, axis=axis, zi=zi)


def _sigtools() -> ModuleType:
    """scipy.signal's C extension ``_sigtools``, loaded from its file.

    ``import scipy.signal._sigtools`` runs ``scipy/signal/__init__.py`` first, which
    imports all of scipy.signal: 1.5 s of a master's start-up here, for one function.
    The extension itself needs numpy only.  A scipy that has it elsewhere raises
    ImportError, and the public ``lfilter`` is used.
    """
    import importlib.machinery
    import importlib.util
    import sys
    from pathlib import Path

    name = "scipy.signal._sigtools"
    if name in sys.modules:
        return sys.modules[name]
    scipy = importlib.util.find_spec("scipy")
    folders = scipy.submodule_search_locations if scipy is not None else None
    for folder in folders or ():
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = Path(folder) / "signal" / f"_sigtools{suffix}"
            if path.is_file():
                loader = importlib.machinery.ExtensionFileLoader(name, str(path))
                spec = importlib.util.spec_from_loader(name, loader)
                if spec is None:
                    continue
                module = importlib.util.module_from_spec(spec)
                loader.exec_module(module)
                return module
    raise ImportError(f"{name}: no extension file under scipy/signal")


#: Below this horizon the plain recursion is cheaper than a call into scipy.
_PLAIN_MAX_HORIZON = 12


def predict_plain(theta, f: SlotHistory, v: SlotHistory, j0: int, n: int) -> float:
    """Plain eq. (9) recursion: f̂(j) = −Σβ_i f̂(j−i) + Σγ_i v(j−i), j = j0+1 … n."""
    b1, b2, b3, g1, g2, g3 = theta
    y1, y2, y3 = f[j0], f[j0 - 1], f[j0 - 2]
    x1, x2 = v[j0 - 1], v[j0 - 2]
    for j in range(j0 + 1, n + 1):
        x0 = v[j - 1]
        y = -b1 * y1 - b2 * y2 - b3 * y3 + g1 * x0 + g2 * x1 + g3 * x2
        y3, y2, y1 = y2, y1, y
        x2, x1 = x1, x0
    return y1


class ArxPredictor:
    """k-step predictor; ``predict`` returns the saturated f̂_s(n) and the raw value.

    Parameters
    ----------
    f_max_N : saturation bound, |f̂_s| ≤ f_max_N ("restricting f_s to a certain bound").
    """

    def __init__(self, f_max_N: float):
        self.f_max_N = f_max_N
        self._b = np.zeros(4)
        self._a = np.array([1.0, 0.0, 0.0, 0.0])
        self._zi = np.zeros(3)
        self._filter = linear_filter()

    def predict_raw(self, theta, f: SlotHistory, v: SlotHistory, j0: int, n: int) -> float:
        """Unsaturated f̂_s(n) from the measurement at slot ``j0`` (``theta`` a 6-sequence)."""
        h = n - j0
        if h <= _PLAIN_MAX_HORIZON:
            return f[j0] if h <= 0 else predict_plain(theta, f, v, j0, n)
        b1, b2, b3, g1, g2, g3 = theta
        fb, vb, mask = f.buf, v.buf, f.mask
        y1, y2, y3 = fb[j0 & mask], fb[(j0 - 1) & mask], fb[(j0 - 2) & mask]
        x1, x2 = vb[(j0 - 1) & mask], vb[(j0 - 2) & mask]
        # Filter v(j0 … n−1) → f(j0+1 … n): b = [γ1 γ2 γ3 0], a = [1 β1 β2 β3], with
        # the DF-II-transposed state that reproduces the measured past exactly.
        self._b[0], self._b[1], self._b[2] = g1, g2, g3
        self._a[1], self._a[2], self._a[3] = b1, b2, b3
        zi = self._zi
        zi[0] = g2 * x1 + g3 * x2 - b1 * y1 - b2 * y2 - b3 * y3
        zi[1] = g3 * x1 - b2 * y1 - b3 * y2
        zi[2] = -b3 * y1
        y, _ = self._filter(self._b, self._a, v.window(j0, h), -1, zi)
        return float(y[-1])

    def saturate(self, f_N: float) -> float:
        lim = self.f_max_N
        if f_N != f_N:  # NaN from a diverged model: predict nothing rather than poison W
            return 0.0
        return lim if f_N > lim else -lim if f_N < -lim else f_N
