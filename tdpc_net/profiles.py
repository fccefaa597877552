"""Netem-style delay profiles (docs/design.md §2.3): parsing, validation and sampling.

A profile is a TOML file with a ``[forward]`` (master → slave) and a
``[backward]`` (slave → master) table.  Each direction behaves like one Linux
``tc qdisc … netem`` instance:

* ``delay_ms``, ``jitter_ms``, ``correlation_pct``, ``distribution``
  (``uniform | normal | pareto | paretonormal``): the delay is
  ``delay + jitter·Z`` with Z drawn through the inverse distribution from a
  uniform number correlated with the previous one as netem's ``get_crandom``
  does (``u = ρ·u_prev + (1−ρ)·u_new``).  As netem's tables, Z is clipped to
  ±4 and a negative delay to 0; without ``distribution`` the jitter is uniform,
  as netem's.  ``pareto`` is netem's table, the Pareto law of
  shape 3 shifted to zero mean and scaled by 4/3; ``paretonormal`` is netem's
  mix at equal quantile, ``(normal + 3·pareto)/4``.
* ``loss_pct`` (+ ``loss_correlation_pct``), or a ``[<dir>.gemodel]`` table with
  netem's Gilbert–Elliott parameters ``p_pct``, ``r_pct`` (default 100 − p),
  ``loss_bad_pct`` (1−h, default 100) and ``loss_good_pct`` (1−k, default 0).
* ``duplicate_pct``, ``reorder_pct`` with ``gap`` (a reordered message skips
  the delay, as netem sends it at once), ``corrupt_pct`` (flips one bit of the
  encoded message: the receivers' validation must catch it).
* ``order``: ``"netem"`` (jitter may reorder, as netem's tfifo) or ``"fifo"``
  (a message is never delivered before one sent earlier in its direction).
* ``[[<dir>.schedule]]``: base-delay changes ``{at_s, delay_ms, ramp_s = 0}``:
  a step at ``at_s``, or a linear ramp from the current base over ``ramp_s``.
* ``trace = "file.csv"``: a ``time_s,delay_ms`` CSV replayed as the base delay
  (each sample held until the next), relative to the profile file.

Where this differs from netem: a duplicate shares the original's loss draw
(netem re-enqueues the copy, which draws again); one random stream serves
all of a direction's draws, so enabling, say, ``corrupt_pct`` changes the
delays drawn; ``distribution`` without jitter and ``reorder_pct`` without
delay are accepted (``tc`` refuses them) and have no effect.

Top level: ``description``, ``seed`` (the two directions draw from independent
streams of it) and ``playout_ms`` (the slave's playout delay; default: the
largest forward base delay plus twice the forward jitter).  Times are relative
to the start of the run; the sampler is a pure function of its seed and the
message stamps, so a real-time run and an offline run see the same delays.
"""

from __future__ import annotations

import csv
import math
import random
from bisect import bisect_right
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from statistics import NormalDist
from typing import Any, Mapping

from .tomlfile import read_text, read_toml

DISTRIBUTIONS = ("uniform", "normal", "pareto", "paretonormal")
ORDERS = ("netem", "fifo")
#: the package that holds the shipped profiles (the repository's ``netem_profiles/``)
SHIPPED_PACKAGE = "tdpc_net.netem_profiles"
_Z_CLIP = 4.0          # netem's tables are int16 / 8192: |Z| ≤ 4
_NORMAL = NormalDist()


class ProfileError(ValueError):
    """A profile file, key or value is not acceptable."""


@dataclass(frozen=True)
class Step:
    at_s: float
    delay_ms: float
    ramp_s: float = 0.0


@dataclass(frozen=True)
class GilbertElliott:
    p_pct: float
    r_pct: float
    loss_bad_pct: float = 100.0
    loss_good_pct: float = 0.0


@dataclass(frozen=True)
class DirectionProfile:
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    correlation_pct: float = 0.0
    distribution: str = "uniform"        #: netem's default when no table is given
    loss_pct: float = 0.0
    loss_correlation_pct: float = 0.0
    gemodel: GilbertElliott | None = None
    duplicate_pct: float = 0.0
    reorder_pct: float = 0.0
    reorder_correlation_pct: float = 0.0
    gap: int = 1
    corrupt_pct: float = 0.0
    order: str = "netem"
    schedule: tuple[Step, ...] = ()
    trace: tuple[tuple[float, float], ...] = ()   #: (time_s, delay_ms), sorted
    trace_file: str | None = None
    _trace_times: tuple[float, ...] = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_trace_times", tuple(t for t, _ in self.trace))

    def base_delay_ms(self, t_s: float) -> float:
        """The base delay at time ``t_s``: constant, scheduled or traced."""
        if self.trace:
            i = bisect_right(self._trace_times, t_s) - 1
            return self.trace[max(i, 0)][1]
        d = self.delay_ms
        for s in self.schedule:
            if t_s < s.at_s:
                break
            if s.ramp_s > 0.0 and t_s < s.at_s + s.ramp_s:
                return d + (s.delay_ms - d) * (t_s - s.at_s) / s.ramp_s
            d = s.delay_ms
        return d

    def max_base_delay_ms(self) -> float:
        if self.trace:
            return max(d for _, d in self.trace)
        return max([self.delay_ms, *(s.delay_ms for s in self.schedule)])


@dataclass(frozen=True)
class Profile:
    name: str
    forward: DirectionProfile
    backward: DirectionProfile
    description: str = ""
    seed: int = 0
    playout_ms: float | None = None
    path: str | None = None

    @property
    def playout_delay_ms(self) -> float:
        """The slave's playout delay: given, or max forward base delay + 2·jitter."""
        if self.playout_ms is not None:
            return self.playout_ms
        return self.forward.max_base_delay_ms() + 2.0 * self.forward.jitter_ms

    def sampler(self, direction: str) -> "DirectionSampler":
        """A fresh sampler of ``"forward"`` or ``"backward"`` with its own seed stream."""
        prof = {"forward": self.forward, "backward": self.backward}[direction]
        return DirectionSampler(prof, seed=(self.seed, direction))


# -- parsing -------------------------------------------------------------------------------

_DIR_KEYS = set(DirectionProfile.__dataclass_fields__) - {"trace_file", "_trace_times"}
_TOP_KEYS = {"description", "seed", "playout_ms", "forward", "backward"}


def _number(where: str, key: str, value: Any, *, lo: float = 0.0, hi: float | None = None,
            integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProfileError(f"{where}: {key} = {value!r}: expected a number")
    if integer and not isinstance(value, int):
        raise ProfileError(f"{where}: {key} = {value!r}: expected an integer")
    try:
        finite = math.isfinite(value)
    except OverflowError:
        finite = False
    if not finite:
        raise ProfileError(f"{where}: {key} = {value!r}: must be finite")
    if value < lo:
        raise ProfileError(f"{where}: {key} = {value!r}: must be >= {lo:g}")
    if hi is not None and value > hi:
        raise ProfileError(f"{where}: {key} = {value!r}: must be <= {hi:g}")
    if integer and value > 1_000_000:
        raise ProfileError(f"{where}: {key} = {value!r}: must be <= 1000000")
    return value


def _pct(where: str, key: str, value: Any) -> float:
    return float(_number(where, key, value, lo=0.0, hi=100.0))


def _read_trace(where: str, path: Path) -> tuple[tuple[float, float], ...]:
    text = read_text(path, ProfileError, "trace file", prefix=f"{where}: trace = {str(path)!r}")
    rows: list[tuple[float, float]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), 1):
        if not row or row[0].strip().startswith("#"):
            continue
        if lineno == 1 and row[0].strip() == "time_s":
            continue
        if len(row) != 2:
            raise ProfileError(f"{path}:{lineno}: expected 'time_s,delay_ms', got {','.join(row)!r}")
        try:
            t, d = float(row[0]), float(row[1])
        except ValueError:
            raise ProfileError(f"{path}:{lineno}: not a number in {','.join(row)!r}") from None
        if not (math.isfinite(t) and math.isfinite(d)) or d < 0 or t < 0:
            raise ProfileError(f"{path}:{lineno}: time and delay must be finite and >= 0, got {','.join(row)!r}")
        if rows and t <= rows[-1][0]:
            raise ProfileError(f"{path}:{lineno}: times must increase, {t:g} after {rows[-1][0]:g}")
        rows.append((t, d))
    if not rows:
        raise ProfileError(f"{path}: trace file has no samples")
    return tuple(rows)


def _gemodel(gw: str, g: Any) -> GilbertElliott:
    """A Gilbert–Elliott loss model table (netem's ``loss gemodel p r 1-h 1-k``)."""
    if not isinstance(g, Mapping):
        raise ProfileError(f"{gw}: expected a table, got {g!r}")
    allowed = {"p_pct", "r_pct", "loss_bad_pct", "loss_good_pct"}
    if set(g) - allowed:
        raise ProfileError(f"{gw}: unknown key {sorted(set(g) - allowed)[0]!r}; known keys: "
                           f"{', '.join(sorted(allowed))}")
    if "p_pct" not in g:
        raise ProfileError(f"{gw}: p_pct is required")
    p = _pct(gw, "p_pct", g["p_pct"])
    return GilbertElliott(
        p, _pct(gw, "r_pct", g.get("r_pct", 100.0 - p)),
        _pct(gw, "loss_bad_pct", g.get("loss_bad_pct", 100.0)),
        _pct(gw, "loss_good_pct", g.get("loss_good_pct", 0.0)))


def _schedule(where: str, steps: Any) -> tuple[Step, ...]:
    """The ``[[…schedule]]`` of base-delay steps and ramps, in time order."""
    if not isinstance(steps, list):
        raise ProfileError(f"{where}: schedule must be an array of tables ([[…schedule]])")
    out, last = [], -math.inf
    for i, s in enumerate(steps):
        sw = f"{where}.schedule[{i}]"
        if not isinstance(s, Mapping) or set(s) - {"at_s", "delay_ms", "ramp_s"} \
                or not {"at_s", "delay_ms"} <= set(s):
            raise ProfileError(f"{sw}: expected {{at_s, delay_ms[, ramp_s]}}, got {s!r}")
        step = Step(float(_number(sw, "at_s", s["at_s"])),
                    float(_number(sw, "delay_ms", s["delay_ms"], hi=60_000.0)),
                    float(_number(sw, "ramp_s", s.get("ramp_s", 0.0))))
        if step.at_s < last:
            raise ProfileError(f"{sw}: at_s = {step.at_s:g} before the previous step's end")
        last = step.at_s + step.ramp_s
        out.append(step)
    return tuple(out)


def _direction(where: str, data: Any, base_dir: Path) -> DirectionProfile:
    if not isinstance(data, Mapping):
        raise ProfileError(f"{where}: expected a table, got {data!r}")
    unknown = set(data) - _DIR_KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise ProfileError(f"{where}: unknown key {key!r}; known keys: {', '.join(sorted(_DIR_KEYS))}")
    kw: dict[str, Any] = {}
    for key in ("delay_ms", "jitter_ms"):
        if key in data:
            kw[key] = float(_number(where, key, data[key], hi=60_000.0))
    for key in ("correlation_pct", "loss_pct", "loss_correlation_pct", "duplicate_pct",
                "reorder_pct", "reorder_correlation_pct", "corrupt_pct"):
        if key in data:
            kw[key] = _pct(where, key, data[key])
    if "gap" in data:
        kw["gap"] = int(_number(where, "gap", data["gap"], lo=1, integer=True))
    for key, choices in (("distribution", DISTRIBUTIONS), ("order", ORDERS)):
        if key in data:
            if data[key] not in choices:
                raise ProfileError(f"{where}: {key} = {data[key]!r}: choose one of {', '.join(choices)}")
            kw[key] = data[key]
    if "gemodel" in data:
        kw["gemodel"] = _gemodel(f"{where}.gemodel", data["gemodel"])
        if kw.get("loss_pct", 0.0) > 0:
            raise ProfileError(f"{where}: loss_pct and gemodel are exclusive; give one loss model")
    if "schedule" in data:
        kw["schedule"] = _schedule(where, data["schedule"])
    if "trace" in data:
        if "schedule" in data:
            raise ProfileError(f"{where}: schedule and trace are exclusive")
        if not isinstance(data["trace"], str):
            raise ProfileError(f"{where}: trace = {data['trace']!r}: expected a CSV file name")
        path = (base_dir / data["trace"])
        kw["trace"] = _read_trace(where, path)
        kw["trace_file"] = str(path)
    prof = DirectionProfile(**kw)
    if prof.order == "fifo" and prof.reorder_pct > 0:
        raise ProfileError(f"{where}: reorder_pct = {prof.reorder_pct:g} needs order = \"netem\"")
    return prof


def parse(data: Mapping[str, Any], *, name: str, source: str, base_dir: Path) -> Profile:
    """Validate a profile's TOML data; errors name ``source``, the key and the value."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ProfileError(f"{source}: unknown key {sorted(unknown)[0]!r}; "
                           f"known keys: {', '.join(sorted(_TOP_KEYS))}")
    for key in ("forward", "backward"):
        if key not in data:
            raise ProfileError(f"{source}: missing table [{key}]")
    seed = int(_number(source, "seed", data.get("seed", 0), integer=True))
    playout = data.get("playout_ms")
    if playout is not None:
        playout = float(_number(source, "playout_ms", playout, hi=60_000.0))
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ProfileError(f"{source}: description = {desc!r}: expected a string")
    return Profile(name=name, description=desc, seed=seed, playout_ms=playout,
                   forward=_direction(f"{source}: [forward]", data["forward"], base_dir),
                   backward=_direction(f"{source}: [backward]", data["backward"], base_dir),
                   path=source)


def load(path_or_name: str | Path) -> Profile:
    """Load a shipped profile by name (``paper``, ``jitter``, …), or else a profile file.

    A shipped name is looked up first, so that a file or folder of that name in the
    working directory does not shadow it; anything else must be an existing file.
    """
    name = str(path_or_name)
    if name in shipped():
        with resources.as_file(resources.files(SHIPPED_PACKAGE)) as folder:
            return _load_file(Path(folder) / f"{name}.toml")
    path = Path(path_or_name)
    if not path.is_file():
        what = "is a folder, not a profile file" if path.is_dir() else "no such file"
        raise ProfileError(f"unknown profile {name!r}: not a shipped profile ({', '.join(shipped())}) "
                           f"and {what}")
    return _load_file(path)


def _load_file(path: Path) -> Profile:
    data = read_toml(path, ProfileError, "profile")
    return parse(data, name=path.stem, source=str(path), base_dir=path.parent)


#: transport allowance added to the playout delay, so that a packet due exactly at
#: its slot still arrives before the slave's tick on a real network
PLAYOUT_MARGIN_MS = 2.0


def playout_ticks(profile: Profile, dt_ns: int, margin_ms: float = PLAYOUT_MARGIN_MS) -> int:
    """D = ceil((playout + margin)/ΔT): the slave applies packet n at its tick n + D."""
    return -(-round((profile.playout_delay_ms + margin_ms) * 1e6) // dt_ns)


def max_round_trip_ticks(profile: Profile, dt_ns: int) -> int:
    """The longest horizon the master can meet: playout + the largest backward delay."""
    b = profile.backward
    worst_ms = b.max_base_delay_ms() + 4.0 * b.jitter_ms + PLAYOUT_MARGIN_MS
    return playout_ticks(profile, dt_ns) + -(-round(worst_ms * 1e6) // dt_ns)


def shipped() -> list[str]:
    """The names of the profiles that ship with the package, sorted."""
    return sorted(r.name.removesuffix(".toml") for r in resources.files(SHIPPED_PACKAGE).iterdir()
                  if r.name.endswith(".toml"))


def constant(tf_s: float, tb_s: float, name: str = "constant") -> Profile:
    """A profile of two constant delays (the paper's channel)."""
    return Profile(name=name, forward=DirectionProfile(delay_ms=tf_s * 1e3),
                   backward=DirectionProfile(delay_ms=tb_s * 1e3))


# -- sampling ------------------------------------------------------------------------------

def _pareto_z(u: float) -> float:
    # netem's pareto table: x = u^(−1/3) (shape 3, scale 1, mean 1.5), (x − 1.5)·4/3
    return (max(1.0 - u, 1e-12) ** (-1.0 / 3.0) - 1.5) * (4.0 / 3.0)


def _deviate(distribution: str, u: float) -> float:
    """Z for a uniform number u in [0, 1) through netem's inverse distribution."""
    if distribution == "uniform":
        return 2.0 * u - 1.0
    u = min(max(u, 1e-12), 1.0 - 1e-12)
    if distribution == "normal":
        z = _NORMAL.inv_cdf(u)
    elif distribution == "pareto":
        z = _pareto_z(u)
    else:  # paretonormal: netem's (normal + 3·pareto)/4 at equal quantile
        z = (_NORMAL.inv_cdf(u) + 3.0 * _pareto_z(u)) / 4.0
    return max(-_Z_CLIP, min(_Z_CLIP, z))


class _CorrelatedUniform:
    """netem's get_crandom: u = ρ·u_prev + (1 − ρ)·u_new."""

    def __init__(self, rng: random.Random, correlation_pct: float):
        self.rng, self.rho = rng, correlation_pct / 100.0
        self.last = rng.random()

    def __call__(self) -> float:
        u = self.rng.random()
        if self.rho:
            u = self.rho * self.last + (1.0 - self.rho) * u
            self.last = u
        return u


class DirectionSampler:
    """Per-message fate in one direction: ``sample(stamp_ns)`` → copies.

    Each copy is ``(delay_ns, corrupt)``: ``corrupt`` is 0 for an intact copy,
    else a positive integer that selects the bit to flip.  No copies: dropped.
    Counters: ``n_sampled, n_dropped, n_duplicated, n_reordered, n_corrupted``.
    """

    def __init__(self, prof: DirectionProfile, *, seed: Any):
        self.prof = prof
        rng = random.Random(repr(seed))
        self._delay_u = _CorrelatedUniform(rng, prof.correlation_pct)
        self._loss_u = _CorrelatedUniform(rng, prof.loss_correlation_pct)
        self._reorder_u = _CorrelatedUniform(rng, prof.reorder_correlation_pct)
        self._rng = rng
        self._ge_bad = False
        self._counter = 0
        self._last_due_ns = -(1 << 62)
        self.n_sampled = self.n_dropped = self.n_duplicated = 0
        self.n_reordered = self.n_corrupted = 0

    def _lost(self) -> bool:
        g = self.prof.gemodel
        rnd = self._rng.random
        if g is None:
            return self.prof.loss_pct > 0.0 and self._loss_u() * 100.0 < self.prof.loss_pct
        # netem's CLG_GILB_ELL: transition, then the loss draw of the state it was in
        if not self._ge_bad:
            if rnd() * 100.0 < g.p_pct:
                self._ge_bad = True
            return rnd() * 100.0 < g.loss_good_pct
        if rnd() * 100.0 < g.r_pct:
            self._ge_bad = False
        return rnd() * 100.0 < g.loss_bad_pct

    def _one_copy(self, stamp_ns: int) -> tuple[int, int]:
        p = self.prof
        rnd = self._rng.random
        reorder = False
        if p.reorder_pct > 0.0:
            if self._counter < p.gap - 1 or self._reorder_u() * 100.0 >= p.reorder_pct:
                self._counter += 1
            else:
                self._counter = 0
                reorder = True
        if reorder:
            self.n_reordered += 1
            delay_ms = 0.0
        else:
            base = p.base_delay_ms(stamp_ns * 1e-9)
            z = _deviate(p.distribution, self._delay_u()) if p.jitter_ms > 0.0 else 0.0
            delay_ms = max(0.0, base + p.jitter_ms * z)
        delay_ns = round(delay_ms * 1e6)
        if p.order == "fifo":
            due = max(stamp_ns + delay_ns, self._last_due_ns)
            self._last_due_ns = due
            delay_ns = due - stamp_ns
        corrupt = 0
        if p.corrupt_pct > 0.0 and rnd() * 100.0 < p.corrupt_pct:
            corrupt = 1 + self._rng.getrandbits(31)
            self.n_corrupted += 1
        return delay_ns, corrupt

    def sample(self, stamp_ns: int) -> tuple[tuple[int, int], ...]:
        self.n_sampled += 1
        p = self.prof
        count = 1
        if p.duplicate_pct > 0.0 and self._rng.random() * 100.0 < p.duplicate_pct:
            count += 1
        if self._lost():
            count -= 1
        if count == 0:
            self.n_dropped += 1
            return ()
        if count == 2:
            self.n_duplicated += 1
        return tuple(self._one_copy(stamp_ns) for _ in range(count))


def summary_line(profile: Profile) -> str:
    """One line per profile for ``tdpc-net profiles``."""
    def part(d: DirectionProfile) -> str:
        s = f"{d.delay_ms:g} ms"
        if d.trace:
            s = f"trace {Path(d.trace_file or '').name} ({len(d.trace)} samples)"
        elif d.schedule:
            s += " → " + " → ".join(f"{st.delay_ms:g}" for st in d.schedule) + " ms"
        if d.jitter_ms:
            s += f" ±{d.jitter_ms:g} {d.distribution}"
        if d.gemodel:
            s += f", GE loss p={d.gemodel.p_pct:g}% r={d.gemodel.r_pct:g}%"
        elif d.loss_pct:
            s += f", loss {d.loss_pct:g}%"
        for key, label in (("duplicate_pct", "dup"), ("reorder_pct", "reorder"), ("corrupt_pct", "corrupt")):
            if getattr(d, key):
                s += f", {label} {getattr(d, key):g}%"
        return s
    return (f"{profile.name:<16} fwd {part(profile.forward)} | bwd {part(profile.backward)}"
            + (f" — {profile.description}" if profile.description else ""))


__all__ = ["Profile", "DirectionProfile", "DirectionSampler", "ProfileError", "load", "parse",
           "shipped", "constant", "summary_line", "playout_ticks", "PLAYOUT_MARGIN_MS"]
