"""Passivity controllers of Table I, into-network signs (docs/design.md §1.4).

With ``W = W(n)``, ``Wp = W⁺(n−1)``, ``cm = Wp + ΔT·P_m``, ``cs = Wp + ΔT·P_s``:

case 1: W < 0, P_m < 0, P_s ≥ 0                  α_m = −W/(ΔT v_m²),  α_s = 0
case 2: W < 0, P_m ≥ 0, P_s < 0                  α_m = 0,             α_s = −W/(ΔT f̂²)
case 3: W < 0, P_m < 0, P_s < 0, cm < 0, cs < 0  α_m = −P_m/v_m²,     α_s = −cs/(ΔT f̂²)
case 4: W < 0, P_m < 0, P_s < 0, cm ≥ 0, cs < 0  α_m = 0,
        α_s = −(Wp + ΔT(P_s − P_m))/(ΔT f̂²) as printed;  Ryu: −cs/(ΔT f̂²)
case 5: W < 0, P_m < 0, P_s < 0, cm < 0, cs ≥ 0  α_s = 0,
        α_m = −(Wp + ΔT(P_m − P_s))/(ΔT v_m²) as printed;  Ryu: −cm/(ΔT v_m²)
case 6: W ≥ 0, ΔW < 0, P_m ≥ 0, P_s ≤ 0          α_m = 0,             α_s = −ΔW/(ΔT f̂²)
        with ΔW = W − Wp, the energy derivative times ΔT.

The OCR'd headers "(W(n−1)+P)/P < 0" are read as the signs of cm and cs, and
"f_s γ̂(n)²" as f̂_s(n)².  Which rows act is a :class:`Rows`: :data:`RYU` =
cases 1–5 with Ryu's rows 4/5 (``tdpa``, the paper's baseline [5]); :data:`PRINTED`
= cases 1–5 as printed (``ptdpc``, Fig. 5); :data:`WITH_DERIVATIVE` = cases 1–6
(``ptdpc-deriv``, Fig. 6); :data:`OBSERVE_ONLY` acts on no row (``none``).

An α asked to be negative (it would inject energy) is clipped to 0 and flagged.
W < 0 with no matching row takes no action and is flagged.  The denominator
guards are :func:`alphas`.
"""

from __future__ import annotations

from typing import NamedTuple

#: case codes beyond 1..6
NO_CASE = 0
UNMATCHED = -1


class Rows(NamedTuple):
    """Which rows of Table I act."""

    acts: bool = True          #: False: observe only, no row acts
    ryu_4_5: bool = False      #: rows 4 and 5 as Ryu et al. (−cs, −cm) instead of as printed
    case6: bool = False        #: the energy-derivative row 6


OBSERVE_ONLY = Rows(acts=False)
RYU = Rows(ryu_4_5=True)
PRINTED = Rows()
WITH_DERIVATIVE = Rows(case6=True)


class Table1Result(NamedTuple):
    case: int         #: 1..6, NO_CASE (nothing to do) or UNMATCHED (W < 0, no row)
    E_m_J: float      #: energy the master port must dissipate this tick, ΔT·α_m·v_m² ≥ 0
    E_s_J: float      #: energy the slave port must dissipate this tick, ΔT·α_s·f̂_s² ≥ 0
    clipped: bool     #: a row asked for a negative α (energy injection) and was clipped to 0


def table1(rows: Rows, W: float, Wp: float, P_m: float, P_s: float, dt: float) -> Table1Result:
    """Select the Table I row for one tick and the energy each port must dissipate.

    Table I's α's are these energies divided by their denominators,
    ``α_m = E_m/(ΔT v_m²)`` and ``α_s = E_s/(ΔT f̂_s²)`` (see :func:`alphas`); e.g.
    case 3's ``α_m = −P_m/v_m²`` is ``E_m = −ΔT·P_m``.  Written this way the row
    selection never divides, and the guards live in one place.

    Parameters
    ----------
    rows : which rows act (:data:`OBSERVE_ONLY`, :data:`RYU`, :data:`PRINTED`, :data:`WITH_DERIVATIVE`).
    W : W(n), observed energy before the correction [J].
    Wp : W⁺(n−1), corrected energy of the previous tick [J].
    P_m, P_s : port powers into the network [W].
    dt : ΔT [s].
    """
    if not rows.acts:
        return Table1Result(NO_CASE if W >= 0.0 else UNMATCHED, 0.0, 0.0, False)
    Em = Es = 0.0
    if W < 0.0:
        cm = Wp + dt * P_m
        cs = Wp + dt * P_s
        if P_m < 0.0 and P_s >= 0.0:
            case, Em = 1, -W
        elif P_m >= 0.0 and P_s < 0.0:
            case, Es = 2, -W
        elif P_m < 0.0 and P_s < 0.0:
            if cm < 0.0 and cs < 0.0:
                case, Em, Es = 3, -dt * P_m, -cs
            elif cm >= 0.0 and cs < 0.0:
                case, Es = 4, -(cs if rows.ryu_4_5 else Wp + dt * (P_s - P_m))
            elif cm < 0.0 and cs >= 0.0:
                case, Em = 5, -(cm if rows.ryu_4_5 else Wp + dt * (P_m - P_s))
            else:
                return Table1Result(UNMATCHED, 0.0, 0.0, False)
        else:
            return Table1Result(UNMATCHED, 0.0, 0.0, False)
    elif rows.case6:
        dW = W - Wp                                  # ΔW = ΔT·(P_m + P_s) = ΔT·dW/dt
        if dW < 0.0 and P_m >= 0.0 and P_s <= 0.0:
            case, Es = 6, -dW
        else:
            return Table1Result(NO_CASE, 0.0, 0.0, False)
    else:
        return Table1Result(NO_CASE, 0.0, 0.0, False)
    clipped = Em < 0.0 or Es < 0.0
    return Table1Result(case, Em if Em > 0.0 else 0.0, Es if Es > 0.0 else 0.0, clipped)


def alphas(result: Table1Result, v_m2: float, f_hat2: float, dt: float,
           eps_v2: float, eps_f2: float) -> tuple[float, float, bool]:
    """(α_m, α_s, guarded): Table I's α's with the denominator guards of docs/design.md §1.4.

    A port whose denominator is below its ε (``v_m² < eps_v2``, ``f̂_s² < eps_f2``,
    or exactly 0) takes no action this tick: the energy debt stays in W⁺ and is
    carried to the next tick.
    """
    am = as_ = 0.0
    guarded = False
    if result.E_m_J > 0.0:
        if v_m2 > 0.0 and v_m2 >= eps_v2:
            am = result.E_m_J / (dt * v_m2)
        else:
            guarded = True
    if result.E_s_J > 0.0:
        if f_hat2 > 0.0 and f_hat2 >= eps_f2:
            as_ = result.E_s_J / (dt * f_hat2)
        else:
            guarded = True
    return am, as_, guarded
