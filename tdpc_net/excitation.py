"""The operator's velocity command ``v_cmd(t)`` and its integral ``x_cmd(t)`` (docs/design.md §1.5, §3.15).

The operator's hand tracks the command with a PD,
``f_h = B_h (v_cmd − v_m) + K_h (x_cmd − x_m)``; this module only defines the
command, as pure functions of the time since the start of the run (no clock):

* ``sine``: ``v = a sin ωt``, ``x = (a/ω)(1 − cos ωt)``, ``ω = 2πf`` (the paper's);
* ``multisine``: ``v = Σ a_i sin ω_i t``, ``x = Σ (a_i/ω_i)(1 − cos ω_i t)``, zero phases;
* ``chirp``: a linear sweep ``f0 → f1`` over ``sweep_s``, then ``f1`` with a
  continuous phase; ``x`` in closed form with complex error functions;
* ``trajectory``: a recorded CSV of ``t_s`` and ``x_m`` (a clamped cubic spline)
  or ``v_mps`` (linear interpolation).

For every excitation ``x_cmd(t) = ∫_0^t v_cmd dτ`` exactly (up to rounding), and
``x_cmd(0) = 0``.  Before ``t = 0`` (and before a trajectory's first sample) the
command is at rest: ``v_cmd = 0``, ``x_cmd = 0``.  :func:`from_operator` builds
the excitation of an ``[operator]`` section through the :data:`BUILDERS` registry.
Evaluation is scalar Python arithmetic (``math``, ``bisect``): it runs once per
control tick.
"""

from __future__ import annotations

import cmath
import csv
import io
import math
import numbers
import os
from abc import ABC, abstractmethod
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import InitVar, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
# scipy is imported where a chirp or a trajectory is built, not with the module: the
# command line judges a scenario before scipy loads (tdpc_net/runtime/cli.py)

#: the columns a trajectory CSV may have after ``t_s``, and what they hold
TRAJECTORY_COLUMNS = {"x_m": "position", "v_mps": "velocity"}
_ACCEPTED_HEADERS = " or ".join(f"'t_s,{c}' ({what})" for c, what in TRAJECTORY_COLUMNS.items())
_E_I_PI_4 = cmath.exp(0.25j * math.pi)          # e^{iπ/4}


class ExcitationError(ValueError):
    """An excitation parameter or a trajectory file is not acceptable."""


class Excitation(ABC):
    """The operator's command: ``v_cmd(t)`` and ``x_cmd(t) = ∫_0^t v_cmd``, in SI units.

    Attributes
    ----------
    name : str
        The registry name: ``"sine"``, ``"multisine"``, ``"chirp"``, ``"trajectory"`` or ``"live"``.
    """

    name: ClassVar[str]

    @abstractmethod
    def v_cmd_mps(self, t_s: float) -> float:
        """The commanded velocity at ``t_s`` (m/s); 0 for ``t_s < 0``."""

    @abstractmethod
    def x_cmd_m(self, t_s: float) -> float:
        """The commanded position at ``t_s`` (m): ``∫_0^t v_cmd``; 0 for ``t_s ≤ 0``."""

    @property
    @abstractmethod
    def peak_mps(self) -> float:
        """An upper bound of ``|v_cmd(t)|`` over all ``t`` (m/s)."""

    @property
    @abstractmethod
    def peak_x_m(self) -> float:
        """The size (half the peak-to-peak) of the position excursion (m)."""

    @property
    @abstractmethod
    def highest_hz(self) -> float:
        """The highest frequency the command excites (Hz)."""


def _real(where: str, value: Any, *, positive: bool) -> float:
    """``value`` as a finite float, ``> 0`` if ``positive`` else ``≥ 0``; ``where`` names it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ExcitationError(f"{where} = {value!r}: expected a number")
    x = float(value)
    if not math.isfinite(x) or (x <= 0.0 if positive else x < 0.0):
        raise ExcitationError(f"{where} = {value!r}: must be finite and {'> 0' if positive else '>= 0'}")
    return x


def _reals(where: str, values: Any, *, positive: bool) -> tuple[float, ...]:
    """A non-empty sequence of numbers as a tuple of floats (see :func:`_real`)."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
        raise ExcitationError(f"{where} = {values!r}: expected a sequence of numbers")
    if len(values) == 0:
        raise ExcitationError(f"{where}: empty; a multisine needs at least one component")
    return tuple(_real(f"{where}[{i}]", v, positive=positive) for i, v in enumerate(values))


# ----------------------------------------------------------------------------- sine


@dataclass(frozen=True)
class Sine(Excitation):
    """``v = a sin ωt``, ``x = (a/ω)(1 − cos ωt)``, ``ω = 2πf`` (the paper's command).

    Parameters
    ----------
    amplitude_mps : float
        ``a`` (m/s), ``≥ 0``.
    frequency_hz : float
        ``f`` (Hz), ``> 0``.
    """

    name: ClassVar[str] = "sine"
    amplitude_mps: float
    frequency_hz: float
    _omega: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude_mps", _real("operator.amplitude_mps", self.amplitude_mps,
                                                        positive=False))
        object.__setattr__(self, "frequency_hz", _real("operator.frequency_hz", self.frequency_hz,
                                                       positive=True))
        object.__setattr__(self, "_omega", 2.0 * math.pi * self.frequency_hz)

    def v_cmd_mps(self, t_s: float) -> float:
        if t_s <= 0.0:
            return 0.0
        return self.amplitude_mps * math.sin(self._omega * t_s)

    def x_cmd_m(self, t_s: float) -> float:
        if t_s <= 0.0:
            return 0.0
        # (a/ω)(1 − cos ωt) = (2a/ω) sin²(ωt/2): no cancellation near t = 0
        s = math.sin(0.5 * self._omega * t_s)
        return 2.0 * self.amplitude_mps / self._omega * s * s

    @property
    def peak_mps(self) -> float:
        return self.amplitude_mps

    @property
    def peak_x_m(self) -> float:
        return self.amplitude_mps / (2.0 * math.pi * self.frequency_hz)

    @property
    def highest_hz(self) -> float:
        return self.frequency_hz


# ----------------------------------------------------------------------------- multisine


@dataclass(frozen=True)
class Multisine(Excitation):
    """``v = Σ a_i sin ω_i t``, ``x = Σ (a_i/ω_i)(1 − cos ω_i t)``, ``ω_i = 2π f_i``.

    All phases are zero, so ``v(0) = x(0) = 0`` as for the sine.

    Parameters
    ----------
    frequencies_hz : tuple of float
        ``f_i`` (Hz), each ``> 0``; at least one.
    amplitudes_mps : tuple of float
        ``a_i`` (m/s), each ``≥ 0``; as many as ``frequencies_hz``.
    """

    name: ClassVar[str] = "multisine"
    frequencies_hz: tuple[float, ...]
    amplitudes_mps: tuple[float, ...]
    _terms: tuple[tuple[float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        f = _reals("operator.frequencies_hz", self.frequencies_hz, positive=True)
        a = _reals("operator.amplitudes_mps", self.amplitudes_mps, positive=False)
        if len(f) != len(a):
            raise ExcitationError(f"operator.frequencies_hz has {len(f)} entries but "
                                  f"operator.amplitudes_mps has {len(a)}; they must have the same length")
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "amplitudes_mps", a)
        # per component: (a_i, ω_i, 2a_i/ω_i)
        object.__setattr__(self, "_terms", tuple(
            (ai, 2.0 * math.pi * fi, 2.0 * ai / (2.0 * math.pi * fi)) for fi, ai in zip(f, a)))

    def v_cmd_mps(self, t_s: float) -> float:
        if t_s <= 0.0:
            return 0.0
        v = 0.0
        for a, w, _ in self._terms:
            v += a * math.sin(w * t_s)
        return v

    def x_cmd_m(self, t_s: float) -> float:
        if t_s <= 0.0:
            return 0.0
        x = 0.0
        for _, w, two_a_over_w in self._terms:
            s = math.sin(0.5 * w * t_s)           # (a/ω)(1 − cos ωt) = (2a/ω) sin²(ωt/2)
            x += two_a_over_w * s * s
        return x

    @property
    def peak_mps(self) -> float:
        return math.fsum(self.amplitudes_mps)

    @property
    def peak_x_m(self) -> float:
        return math.fsum(a / (2.0 * math.pi * f) for f, a in zip(self.frequencies_hz, self.amplitudes_mps))

    @property
    def highest_hz(self) -> float:
        return max(self.frequencies_hz)


# ----------------------------------------------------------------------------- chirp


@dataclass(frozen=True)
class Chirp(Excitation):
    """A linear chirp ``v = a sin φ(t)`` from ``f0`` to ``f1`` over ``sweep_s``, then ``f1``.

    For ``t ≤ T`` (``T = sweep_s``, ``k = (f1 − f0)/T``) the instantaneous
    frequency is ``f(t) = f0 + k t`` and ``φ(t) = 2π(f0 t + k t²/2)``; after
    ``T`` the frequency stays ``f1`` with a continuous phase,
    ``φ(t) = φ(T) + 2π f1 (t − T)``.

    ``x_cmd`` is closed-form.  During the sweep (``k ≠ 0``), completing the
    square in ``φ`` turns ``∫ sin φ`` into a Fresnel integral; written with
    ``K₊(X) = ½ w(e^{iπ/4} X)`` (``w`` the Faddeeva function, the modified
    Fresnel integral of Abramowitz & Stegun 7.3) it is

        x(t) = (a/√|k|) Im[e^{iπ/4} (K₊(X0) − K₊(X(t)) e^{i σ φ(t)})],
        X(t) = f(t) √(π/|k|),  X0 = f0 √(π/|k|),  σ = sign k,

    which stays accurate for a slow sweep (large ``X``), where the textbook
    form ``cos θ ΔS − sin θ ΔC`` with ``θ = π f0²/k`` cancels catastrophically.
    ``k = 0`` (``f0 == f1``) is the sine.  After the sweep,
    ``x(t) = x(T) + (a/ω1)(cos φ(T) − cos φ(t))``.

    Parameters
    ----------
    amplitude_mps : float
        ``a`` (m/s), ``≥ 0``.
    f0_hz, f1_hz : float
        Start and end frequency (Hz), ``> 0``; ``f1 < f0`` sweeps down.
    sweep_s : float
        ``T`` (s), ``> 0``.
    """

    name: ClassVar[str] = "chirp"
    amplitude_mps: float
    f0_hz: float
    f1_hz: float
    sweep_s: float
    _k: float = field(init=False, repr=False, compare=False)
    _sigma: float = field(init=False, repr=False, compare=False)
    _root_pi_over_k: float = field(init=False, repr=False, compare=False)
    _scale: float = field(init=False, repr=False, compare=False)
    _k0_term: complex = field(init=False, repr=False, compare=False)
    _phi_T: float = field(init=False, repr=False, compare=False)
    _x_T: float = field(init=False, repr=False, compare=False)
    _omega1: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "amplitude_mps", _real("operator.amplitude_mps", self.amplitude_mps, positive=False))
        set_(self, "f0_hz", _real("operator.f0_hz", self.f0_hz, positive=True))
        set_(self, "f1_hz", _real("operator.f1_hz", self.f1_hz, positive=True))
        set_(self, "sweep_s", _real("operator.sweep_s", self.sweep_s, positive=True))
        k = (self.f1_hz - self.f0_hz) / self.sweep_s              # Hz/s
        set_(self, "_k", k)
        set_(self, "_sigma", 1.0 if k > 0.0 else -1.0)
        set_(self, "_omega1", 2.0 * math.pi * self.f1_hz)
        if k != 0.0:
            r = math.sqrt(math.pi / abs(k))
            set_(self, "_root_pi_over_k", r)
            set_(self, "_scale", self.amplitude_mps / math.sqrt(abs(k)))
            set_(self, "_k0_term", _E_I_PI_4 * self._kplus(self.f0_hz * r))   # e^{iπ/4} K₊(X0)
        else:
            set_(self, "_root_pi_over_k", math.inf)
            set_(self, "_scale", 0.0)
            set_(self, "_k0_term", 0j)
        set_(self, "_phi_T", self._sweep_phase(self.sweep_s))
        set_(self, "_x_T", self._sweep_x(self.sweep_s))

    @staticmethod
    def _kplus(X: float) -> complex:
        """``K₊(X) = e^{−i(X²+π/4)}/√π ∫_X^∞ e^{iu²} du = ½ w(e^{iπ/4} X)``."""
        from scipy.special import wofz
        return 0.5 * complex(wofz(_E_I_PI_4 * X))

    def _sweep_phase(self, t_s: float) -> float:
        # φ(t) = 2π (f0 t + k t²/2)
        return 2.0 * math.pi * t_s * (self.f0_hz + 0.5 * self._k * t_s)

    def _sweep_x(self, t_s: float) -> float:
        """``a ∫_0^t sin φ`` for ``0 ≤ t ≤ T``."""
        phi = self._sweep_phase(t_s)
        if self._k == 0.0:                      # the sine: (2a/ω) sin²(ωt/2), φ = ωt
            s = math.sin(0.5 * phi)
            return 2.0 * self.amplitude_mps / (2.0 * math.pi * self.f0_hz) * s * s
        # (a/√|k|) Im[e^{iπ/4}(K₊(X0) − K₊(X(t)) e^{iσφ})],  X(t) = (f0 + k t) √(π/|k|)
        X = (self.f0_hz + self._k * t_s) * self._root_pi_over_k
        rot = complex(math.cos(phi), self._sigma * math.sin(phi))
        return self._scale * (self._k0_term - _E_I_PI_4 * self._kplus(X) * rot).imag

    def frequency_hz(self, t_s: float) -> float:
        """The instantaneous frequency ``f(t) = dφ/dt / 2π`` at ``t_s ≥ 0`` (Hz)."""
        if t_s >= self.sweep_s:
            return self.f1_hz
        return self.f0_hz + self._k * max(t_s, 0.0)

    def phase_rad(self, t_s: float) -> float:
        """``φ(t)`` (rad), 0 for ``t_s ≤ 0``."""
        if t_s <= 0.0:
            return 0.0
        if t_s <= self.sweep_s:
            return self._sweep_phase(t_s)
        return self._phi_T + self._omega1 * (t_s - self.sweep_s)   # φ(T) + 2π f1 (t − T)

    def v_cmd_mps(self, t_s: float) -> float:
        if t_s <= 0.0:
            return 0.0
        return self.amplitude_mps * math.sin(self.phase_rad(t_s))

    def x_cmd_m(self, t_s: float) -> float:
        if t_s <= 0.0:
            return 0.0
        if t_s <= self.sweep_s:
            return self._sweep_x(t_s)
        # x(T) + (a/ω1)(cos φ_T − cos(φ_T + ω1 d)) = x(T) + (2a/ω1) sin(φ_T + ω1 d/2) sin(ω1 d/2)
        half = 0.5 * self._omega1 * (t_s - self.sweep_s)
        return self._x_T + 2.0 * self.amplitude_mps / self._omega1 * math.sin(self._phi_T + half) * math.sin(half)

    @property
    def peak_mps(self) -> float:
        return self.amplitude_mps

    @property
    def peak_x_m(self) -> float:
        return self.amplitude_mps / (2.0 * math.pi * min(self.f0_hz, self.f1_hz))

    @property
    def highest_hz(self) -> float:
        return max(self.f0_hz, self.f1_hz)


# ----------------------------------------------------------------------------- trajectory


def _read_text(path: Path) -> str:
    """The file's UTF-8 text (a leading byte-order mark is dropped)."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ExcitationError(f"{path}: cannot read trajectory file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ExcitationError(f"{path}: trajectory file is not UTF-8 text "
                              f"({exc.reason} at byte {exc.start})") from None


def _parse_cell(path: Path, line: int, column: str, cell: str) -> float:
    s = cell.strip()
    if not s:
        raise ExcitationError(f"{path}:{line}: column {column}: empty cell")
    try:
        return float(s)
    except ValueError:
        raise ExcitationError(f"{path}:{line}: column {column}: {s!r} is not a number") from None


def _read_csv(path: Path) -> tuple[str, list[float], list[float], list[int]]:
    """``(column, t_s, values, line numbers)`` of a ``t_s,x_m`` or ``t_s,v_mps`` CSV."""
    reader = csv.reader(io.StringIO(_read_text(path), newline=""))
    header: list[str] | None = None
    column = ""
    ts: list[float] = []
    vs: list[float] = []
    lines: list[int] = []
    for row in reader:
        line = reader.line_num
        if not any(cell.strip() for cell in row):
            continue                            # blank line
        if header is None:
            header = [cell.strip() for cell in row]
            text = ",".join(header)
            try:
                [float(c) for c in header]
            except ValueError:
                pass
            else:
                raise ExcitationError(f"{path}:{line}: no header row (found data {text!r}); the first "
                                      f"line must name the columns: {_ACCEPTED_HEADERS}")
            if len(header) != 2:
                raise ExcitationError(f"{path}:{line}: unknown header {text!r} ({len(header)} columns); "
                                      f"accepted headers: {_ACCEPTED_HEADERS}")
            if header[0] != "t_s":
                raise ExcitationError(f"{path}:{line}: unknown header {text!r} (column 1 {header[0]!r}, "
                                      f"expected 't_s'); accepted headers: {_ACCEPTED_HEADERS}")
            if header[1] not in TRAJECTORY_COLUMNS:
                raise ExcitationError(f"{path}:{line}: unknown header {text!r} (column 2 {header[1]!r}); "
                                      f"accepted headers: {_ACCEPTED_HEADERS}")
            column = header[1]
            continue
        if len(row) != 2:
            raise ExcitationError(f"{path}:{line}: expected 2 cells (t_s,{column}), got {len(row)}: "
                                  f"{','.join(row)!r}")
        ts.append(_parse_cell(path, line, "t_s", row[0]))
        vs.append(_parse_cell(path, line, column, row[1]))
        lines.append(line)
    if header is None:
        raise ExcitationError(f"{path}: empty trajectory file; expected a header {_ACCEPTED_HEADERS} "
                              f"and at least 2 rows")
    return column, ts, vs, lines


@dataclass(frozen=True)
class Trajectory(Excitation):
    """A recorded command: samples of position or velocity against time.

    Build it with :meth:`from_csv`.  Between the first and the last sample:

    * ``column == "x_m"``: ``x_cmd`` is the cubic spline through
      ``(t_i, x_i − x_0)`` with *clamped* ends (``v = 0`` at the first and the
      last sample, so the command starts and stops at rest without a velocity
      step), and ``v_cmd`` its derivative;
    * ``column == "v_mps"``: ``v_cmd`` is the linear interpolation of the
      samples and ``x_cmd`` its exact integral (piecewise quadratic; the
      cumulative trapezoid at the samples).

    Before the first sample ``v_cmd = 0``, ``x_cmd = 0``; after the last,
    ``v_cmd = 0`` and ``x_cmd`` holds its final value.  At the last sample time
    itself ``v_cmd`` is the last sample (``0`` for a position file), so a
    velocity file whose first or last sample is not 0 has a velocity step there.

    Parameters
    ----------
    path : str
        Where the samples come from (named in errors).
    column : str
        ``"x_m"`` (position, m) or ``"v_mps"`` (velocity, m/s).
    t_s : tuple of float
        Sample times (s): finite, ``≥ 0``, strictly increasing; at least 2.
    values : tuple of float
        The samples of ``column``, finite.
    lines : tuple of int, optional
        The file's line number of each sample, for errors (init only).
    """

    name: ClassVar[str] = "trajectory"
    path: str
    column: str
    t_s: tuple[float, ...]
    values: tuple[float, ...]
    lines: InitVar[Sequence[int] | None] = None
    _knots: list[float] = field(init=False, repr=False, compare=False)
    _coef: Sequence[tuple[float, ...]] = field(init=False, repr=False, compare=False)
    _x_end: float = field(init=False, repr=False, compare=False)
    _v_end: float = field(init=False, repr=False, compare=False)
    _peak_mps: float = field(init=False, repr=False, compare=False)
    _peak_x_m: float = field(init=False, repr=False, compare=False)

    # -- construction

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a CSV with a header ``t_s,x_m`` or ``t_s,v_mps`` and one sample per row.

        Blank lines are skipped; cells may be padded with spaces.

        Raises
        ------
        ExcitationError
            The file is missing or not UTF-8, the header is missing or unknown, a
            row has not 2 cells, a cell is not a finite number, times do not
            strictly increase from ``≥ 0``, or there are fewer than 2 rows; the
            message names the file and the line (and column and value).
        """
        p = Path(path)
        column, ts, vs, lines = _read_csv(p)
        return cls(str(p), column, tuple(ts), tuple(vs), lines=tuple(lines))

    def __post_init__(self, lines: Sequence[int] | None) -> None:
        set_ = object.__setattr__
        if self.column not in TRAJECTORY_COLUMNS:
            raise ExcitationError(f"{self.path}: unknown column {self.column!r}; "
                                  f"accepted: {', '.join(TRAJECTORY_COLUMNS)}")
        t = tuple(float(x) for x in self.t_s)
        v = tuple(float(x) for x in self.values)
        if len(t) != len(v):
            raise ExcitationError(f"{self.path}: {len(t)} times but {len(v)} {self.column} samples")

        def where(i: int) -> str:
            return f"{self.path}:{lines[i]}" if lines is not None else f"{self.path}: sample {i}"

        for i, (ti, vi) in enumerate(zip(t, v)):
            for col, x in (("t_s", ti), (self.column, vi)):
                if not math.isfinite(x):
                    raise ExcitationError(f"{where(i)}: column {col}: {x!r} is not finite")
            if i == 0 and ti < 0.0:
                raise ExcitationError(f"{where(i)}: column t_s: {ti!r} is negative; "
                                      f"a trajectory starts at t_s >= 0")
            if i > 0 and not ti > t[i - 1]:
                prev = f"line {lines[i - 1]}" if lines is not None else f"sample {i - 1}"
                raise ExcitationError(f"{where(i)}: column t_s: {ti!r} is not after {t[i - 1]!r} "
                                      f"({prev}); times must strictly increase")
        if len(t) < 2:
            raise ExcitationError(f"{self.path}: {len(t)} data row{'' if len(t) == 1 else 's'}; "
                                  f"a trajectory needs at least 2")
        set_(self, "t_s", t)
        set_(self, "values", v)
        set_(self, "_knots", list(t))
        if self.column == "x_m":
            self._build_position(np.asarray(t), np.asarray(v))
        else:
            self._build_velocity(np.asarray(t), np.asarray(v))

    def _build_position(self, t: np.ndarray, x: np.ndarray) -> None:
        y = x - x[0]
        from scipy.interpolate import CubicSpline
        spline = CubicSpline(t, y, bc_type="clamped")
        c = spline.c                                    # x = c0 dt³ + c1 dt² + c2 dt + c3, dt = t − t_i
        h = np.diff(t)
        # |v| is largest at a knot or where x'' = 6 c0 dt + 2 c1 = 0 inside a segment
        v_knots = np.append(c[2], 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            dt_star = np.where(c[0] != 0.0, -c[1] / (3.0 * c[0]), -1.0)
        inside = (dt_star > 0.0) & (dt_star < h)
        d = dt_star[inside]
        v_star = (3.0 * c[0][inside] * d + 2.0 * c[1][inside]) * d + c[2][inside]
        peak_v = float(np.max(np.abs(np.concatenate([v_knots, v_star]))))
        # x is extreme at a knot or where v = 0
        roots = spline.derivative().roots(extrapolate=False)
        roots = roots[np.isfinite(roots)]
        xs = np.concatenate([y, spline(roots)]) if roots.size else y
        self._store([tuple(map(float, col)) for col in c.T], float(y[-1]), 0.0, peak_v,
                    0.5 * float(np.max(xs) - np.min(xs)))

    def _build_velocity(self, t: np.ndarray, v: np.ndarray) -> None:
        h = np.diff(t)
        s = np.diff(v) / h                              # v = v_i + s_i dt
        X = np.concatenate([[0.0], np.cumsum(0.5 * h * (v[:-1] + v[1:]))])   # cumulative trapezoid
        # x = X_i + v_i dt + (s_i/2) dt²: extreme at a knot or where v = 0 inside a segment
        with np.errstate(divide="ignore", invalid="ignore"):
            dt0 = np.where(s != 0.0, -v[:-1] / s, -1.0)
        inside = (dt0 > 0.0) & (dt0 < h)
        x_star = X[:-1][inside] - v[:-1][inside] ** 2 / (2.0 * s[inside])
        xs = np.concatenate([X, x_star])
        coef = [(0.0, 0.5 * float(si), float(vi), float(Xi)) for si, vi, Xi in zip(s, v[:-1], X[:-1])]
        self._store(coef, float(X[-1]), float(v[-1]), float(np.max(np.abs(v))),
                    0.5 * float(np.max(xs) - np.min(xs)))

    def _store(self, coef: Sequence[tuple[float, ...]], x_end: float, v_end: float,
               peak_mps: float, peak_x_m: float) -> None:
        set_ = object.__setattr__
        set_(self, "_coef", coef)
        set_(self, "_x_end", x_end)
        set_(self, "_v_end", v_end)
        set_(self, "_peak_mps", peak_mps)
        set_(self, "_peak_x_m", peak_x_m)

    # -- evaluation

    @property
    def start_s(self) -> float:
        """The first sample time (s): the command is at rest before it."""
        return self.t_s[0]

    @property
    def end_s(self) -> float:
        """The last sample time (s): the command is at rest after it."""
        return self.t_s[-1]

    def v_cmd_mps(self, t_s: float) -> float:
        i = bisect_right(self._knots, t_s) - 1
        if i < 0:
            return 0.0
        if i >= len(self._coef):
            return self._v_end if t_s == self._knots[-1] else 0.0
        c0, c1, c2, _ = self._coef[i]
        dt = t_s - self._knots[i]
        return (3.0 * c0 * dt + 2.0 * c1) * dt + c2

    def x_cmd_m(self, t_s: float) -> float:
        i = bisect_right(self._knots, t_s) - 1
        if i < 0:
            return 0.0
        if i >= len(self._coef):
            return self._x_end
        c0, c1, c2, c3 = self._coef[i]
        dt = t_s - self._knots[i]
        return ((c0 * dt + c1) * dt + c2) * dt + c3

    @property
    def peak_mps(self) -> float:
        return self._peak_mps

    @property
    def peak_x_m(self) -> float:
        return self._peak_x_m

    @property
    def highest_hz(self) -> float:
        """The Nyquist frequency of the samples, ``1/(2 min Δt)`` (Hz)."""
        return 0.5 / min(b - a for a, b in zip(self.t_s, self.t_s[1:]))


# ----------------------------------------------------------------------------- live


@dataclass(frozen=True)
class Live(Excitation):
    """A command that arrives while a run goes — a person at the operator page, a script (docs/devices.md).

    What a scenario holds of it is what it declares: the command's velocity
    bound ``amplitude_mps`` and its highest frequency ``frequency_hz``, for the
    limits derived from the command (:mod:`tdpc_net.limits`) and the stability
    bound.  Its values are the real-time master's: :class:`HeldLiveCommand`
    holds each sample that arrives; with nobody there the command is rest (0).
    """

    amplitude_mps: float
    frequency_hz: float
    name: ClassVar[str] = "live"

    def __post_init__(self) -> None:
        _real("operator.amplitude_mps", self.amplitude_mps, positive=True)
        _real("operator.frequency_hz", self.frequency_hz, positive=True)

    def v_cmd_mps(self, t_s: float) -> float:
        return 0.0

    def x_cmd_m(self, t_s: float) -> float:
        return 0.0

    @property
    def bound(self) -> Sine:
        """The sine the command is declared to stay within: its peaks and its frequency are the command's."""
        return Sine(self.amplitude_mps, self.frequency_hz)

    @property
    def peak_mps(self) -> float:
        return self.bound.peak_mps

    @property
    def peak_x_m(self) -> float:
        return self.bound.peak_x_m

    @property
    def highest_hz(self) -> float:
        return self.bound.highest_hz


class HeldLiveCommand(Excitation):
    """A live command as the master holds it: the newest sample (x_cmd, v_cmd), held until the next.

    The master's plant takes a command as linear between its samples at a tick's
    ends (:class:`tdpc_net.master_plant.HeldCommandMasterPlant`); a held one is the
    same at both, so each tick integrates a constant command — exactly, whatever
    rate the samples come at.  The runtime calls :meth:`hold` before a tick.
    """

    name: ClassVar[str] = "live"

    def __init__(self, declared: Live):
        self.declared = declared
        self.x_m, self.v_mps = 0.0, 0.0

    def hold(self, x_cmd_m: float, v_cmd_mps: float) -> None:
        """The command from now on (until the next sample)."""
        self.x_m, self.v_mps = x_cmd_m, v_cmd_mps

    def v_cmd_mps(self, t_s: float) -> float:
        return self.v_mps

    def x_cmd_m(self, t_s: float) -> float:
        return self.x_m

    @property
    def peak_mps(self) -> float:
        return self.declared.peak_mps

    @property
    def peak_x_m(self) -> float:
        return self.declared.peak_x_m

    @property
    def highest_hz(self) -> float:
        return self.declared.highest_hz


# ----------------------------------------------------------------------------- registry


def _attr(op: Any, key: str) -> Any:
    try:
        return getattr(op, key)
    except AttributeError:
        raise ExcitationError(f"operator.{key}: missing") from None


def _trajectory(op: Any) -> Trajectory:
    path = _attr(op, "trajectory_csv")
    if path is None:
        raise ExcitationError("operator.trajectory_csv: not set; the trajectory excitation needs a CSV "
                              f"file with a header {_ACCEPTED_HEADERS}")
    return Trajectory.from_csv(path)


#: ``operator.excitation`` → the builder of its :class:`Excitation` from the ``[operator]`` section
BUILDERS: dict[str, Callable[[Any], Excitation]] = {
    "sine": lambda op: Sine(_attr(op, "amplitude_mps"), _attr(op, "frequency_hz")),
    "multisine": lambda op: Multisine(_attr(op, "frequencies_hz"), _attr(op, "amplitudes_mps")),
    "chirp": lambda op: Chirp(_attr(op, "amplitude_mps"), _attr(op, "f0_hz"), _attr(op, "f1_hz"),
                              _attr(op, "sweep_s")),
    "trajectory": _trajectory,
    "live": lambda op: Live(_attr(op, "amplitude_mps"), _attr(op, "frequency_hz")),
}
NAMES = tuple(BUILDERS)


def from_operator(op: Any) -> Excitation:
    """The excitation that ``op.excitation`` names, built from the other attributes of ``op``.

    Parameters
    ----------
    op : object
        An ``[operator]`` section: ``excitation`` and the parameters its builder
        reads (``amplitude_mps``, ``frequency_hz``, ``frequencies_hz``,
        ``amplitudes_mps``, ``f0_hz``, ``f1_hz``, ``sweep_s``, ``trajectory_csv``).

    Raises
    ------
    ExcitationError
        An unknown name (the message lists :data:`NAMES`) or a bad parameter.
    """
    name = _attr(op, "excitation")
    builder = BUILDERS.get(name) if isinstance(name, str) else None
    if builder is None:
        raise ExcitationError(f"operator.excitation = {name!r}: unknown; choose one of {', '.join(NAMES)}")
    return builder(op)
