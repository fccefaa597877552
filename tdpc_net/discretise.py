"""The exact ZOH map of a linear plant, ``Φ = exp(A·ΔT)``, the same bits on every machine (docs/design.md §3.2).

A library matrix exponential (``scipy.linalg.expm``) multiplies through BLAS,
whose kernels the CPU chooses: two machines round the last bit of Φ
differently, and a run's every figure moves by ~1e-10.  Here Φ is computed in
decimal arithmetic (scaling and squaring of the Taylor series, 50 digits),
then rounded once to the nearest float64 — correctly rounded, so identical
wherever Python runs.  This costs ~3 ms a plant; a process keeps the maps it has
computed (a pure function of ``A`` and ``ΔT``), so the cells of a stability map that
share a plant's parameters compute it once.
"""

from __future__ import annotations

from decimal import Decimal, localcontext
from functools import lru_cache
from typing import Sequence

#: decimal digits carried; Φ is then exact far below float64's last bit
DIGITS = 50


def _matmul(X: list[list[Decimal]], Y: list[list[Decimal]]) -> list[list[Decimal]]:
    n = len(X)
    return [[sum((X[i][k] * Y[k][j] for k in range(n)), Decimal(0)) for j in range(n)] for i in range(n)]


def expm_rounded(A: Sequence[Sequence[float]], dt_s: float) -> tuple[tuple[float, ...], ...]:
    """``exp(A·ΔT)``, each entry the float64 nearest the exact value.

    ``A·ΔT`` is formed in float64 (as a numpy product would), then exponentiated exactly.
    """
    return _expm_rounded(tuple(tuple(float(a) for a in row) for row in A), float(dt_s))


@lru_cache(maxsize=1024)
def _expm_rounded(A: tuple[tuple[float, ...], ...], dt_s: float) -> tuple[tuple[float, ...], ...]:
    n = len(A)
    with localcontext() as ctx:
        ctx.prec = DIGITS
        M = [[Decimal(float(A[i][j]) * dt_s) for j in range(n)] for i in range(n)]
        norm = max(sum(abs(x) for x in row) for row in M)
        s = 0
        norm = Decimal(norm)
        while norm > Decimal("0.5"):
            norm /= 2
            s += 1
        scale = Decimal(2) ** s
        M = [[x / scale for x in row] for row in M]
        eye = [[Decimal(1) if i == j else Decimal(0) for j in range(n)] for i in range(n)]
        E, term, k = [row[:] for row in eye], eye, 0
        tiny = Decimal(10) ** -(DIGITS + 5)
        while True:                             # Σ M^k / k!
            k += 1
            term = [[x / k for x in row] for row in _matmul(term, M)]
            E = [[e + t for e, t in zip(er, tr)] for er, tr in zip(E, term)]
            if max(abs(x) for row in term for x in row) < tiny:
                break
        for _ in range(s):                      # exp(M·2^s) = exp(M)^(2^s)
            E = _matmul(E, E)
        return tuple(tuple(float(x) for x in row) for row in E)
