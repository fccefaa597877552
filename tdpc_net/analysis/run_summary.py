"""The summary of a run, computed while its records stream in: memory independent of its length.

A soak runs for hours at 1 kHz.  :func:`tdpc_net.metrics.compute` takes a whole
run's columns; :class:`RunSummary` takes the same records block by block — from
the children's spools while the launcher records them, or from a saved file's
chunks in ``tdpc-net report`` — and keeps only what the summary needs: running
sums, extremes, counts, the rows of each side that wait for the other side's
(a few round trips of them), and fixed-memory sketches where a metric needs a
percentile or a part of the run (docs/metrics.md, "Streaming summary", states
each sketch's error).  Every figure is independent of how the stream was cut
into blocks, so the launcher's summary and ``report``'s of its file are equal.

It is a recorder (``names``, ``document``, ``queue``, ``pump``, ``drain``, the
interface of :mod:`tdpc_net.io.recorder`), and it writes what needs both sides
to ``out`` as it goes: ``/run/energy/W_true``, ``/run/energy/continuous_net``,
``/run/environment/position``, ``/run/estimator/theta_true`` and ``…/theta_error``,
``/run/network/round_trip``, and each side's safe-state entries and exits on
``/run/events``.

Definitions are those of :mod:`tdpc_net.metrics` (docs/metrics.md); the joins:

* by slot: the slave's row of slot n with the master's of tick n (W_true, the
  tracking and prediction errors, contact, drift) once the master has reached n;
* by the slot that made f_md(n): the master's row n with the slave's f_s of
  that slot (force transparency) once the slave has reached it;
* by tick: the master's tick n with the slave's tick n (continuous net energy, θ_true);
* by the relay's delays: the master's horizon at n with the delays the relay applied
  to the packets behind it (:class:`tdpc_net.analysis.round_trip.RoundTrip`), once
  the relay has delivered past them.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

from .. import metrics
from ..controllers import catalog
from ..histogram import LogHistogram
from ..identification import THETA_FIELDS, has_true_model, rel_error, scenario_theta
from ..io.entities import LIVE_LAG, THETA_TRUE_FIELDS
from ..io.recorder import NullRecorder, RunRecorder
from ..metrics import DRIFT_WINDOW_S, IMPULSE_WINDOW_S, NOT_MOTION, StreamingChatter, passive_bound_J, run_keys
from ..scenario import Scenario
from .round_trip import FIELDS as ROUND_TRIP_FIELDS, RoundTrip
from .rows import Columns, Fifo, Keyed, TickRows, n_rows, select
from .segments import count_segments, counted_median, level_segments


class SeqSum:
    """A running sum added in order, one value after the other (as ``np.cumsum``): the same
    result however the values are cut into batches."""

    def __init__(self) -> None:
        self.total = 0.0
        self.n = 0

    def add(self, x: np.ndarray) -> np.ndarray:
        """Add the batch; returns the running sums after each of its values."""
        cum = np.cumsum(np.concatenate(([self.total], np.asarray(x, dtype=np.float64))))[1:]
        if cum.size:
            self.total = float(cum[-1])
            self.n += cum.size
        return cum

    def rms(self) -> float:
        """√(sum/n) of a sum of squares; NaN when nothing was added."""
        return math.sqrt(self.total / self.n) if self.n else math.nan


def _peak(prev: float, x: np.ndarray) -> float:
    """max(prev, max |x|), NaN propagating (as ``np.max``)."""
    return float(np.maximum(prev, np.max(np.abs(x)))) if x.size else prev


def _min0(prev: float, x: np.ndarray) -> float:
    """min(prev, min x, 0), NaN propagating."""
    return float(np.minimum(prev, np.min(x, initial=0.0))) if x.size else prev


class SafeEvents:
    """A side's safe-state entries and exits, as they come."""

    def __init__(self, role: str, out: RunRecorder | None, dt_ns: int, t0_ns: int | None):
        self.role, self.out, self.dt_ns, self.t0_ns = role, out, dt_ns, t0_ns
        self.safe = False

    def add(self, ticks: np.ndarray, safe: np.ndarray) -> None:
        if self.out is None or not len(safe):
            return
        change = np.flatnonzero(np.diff(np.r_[self.safe, safe].astype(np.int8)))
        self.safe = bool(safe[-1])
        for i in change.tolist():
            entered, tick = bool(safe[i]), int(ticks[i])
            t = tick * self.dt_ns
            self.out.event(f"{self.role}: safe state {'entered' if entered else 'left'} at tick {tick}",
                           level="WARN" if entered else "INFO", time_ns=t,
                           wall_ns=None if self.t0_ns is None else self.t0_ns + t)


class ContactEvents:
    """The slave's contacts as they begin and end, on the timelines (``contact`` of its ticks: a wall's,
    MuJoCo's ``ncon > 0``, a robot's report); the first :data:`MAX_CONTACT_EVENTS` of a run, then
    one event saying how many more there were."""

    def __init__(self, out: RunRecorder | None, dt_ns: int, t0_ns: int | None):
        self.out, self.dt_ns, self.t0_ns = out, dt_ns, t0_ns
        self.contact: bool | None = None       # at the last row; None before the first (no event for it)
        self.n_changes = 0
        self.last_tick = 0

    def add(self, ticks: np.ndarray, contact: np.ndarray) -> None:
        if self.out is None or not len(contact):
            return
        c = contact.astype(bool)
        first = c[0] if self.contact is None else self.contact
        change = np.flatnonzero(np.r_[c[0] != first, c[1:] != c[:-1]])
        self.contact, self.last_tick = bool(c[-1]), int(ticks[-1])
        for i in change.tolist():
            self.n_changes += 1
            if self.n_changes <= MAX_CONTACT_EVENTS:
                self._event(f"slave: contact {'made' if c[i] else 'left'} at tick {int(ticks[i])}", int(ticks[i]))

    def finish(self) -> None:
        if self.n_changes > MAX_CONTACT_EVENTS:
            self._event(f"slave: {self.n_changes - MAX_CONTACT_EVENTS} more contact changes, not logged one by one "
                        f"({self.n_changes} in all)", self.last_tick)

    def _event(self, text: str, tick: int) -> None:
        if self.out is None:
            return
        t = tick * self.dt_ns
        self.out.event(text, level="INFO", time_ns=t, wall_ns=None if self.t0_ns is None else self.t0_ns + t)


class Contact:
    """``peak_impulse_N``, ``drift_m``, ``contact_fraction``, ``contact_onsets`` (metrics._contact),
    over the served slots as they come."""

    def __init__(self, dt_s: float):
        self.dt_s = dt_s
        self.served = 0
        self.contact_rows = 0
        self.onsets = 0
        self.prev_contact: bool | None = None
        self.prev_f = math.nan
        self.all_contact = True
        self.step_settled: float | None = None     #: the largest step over the settled slots
        self.step_window: float | None = None      #: … within IMPULSE_WINDOW_S after an onset
        self.window_left = 0                       #: rows of the last onset's window still to come
        self.span = max(1, int(round(IMPULSE_WINDOW_S / dt_s)))
        self.drift_slots = np.empty(0, dtype=np.int64)
        self.drift = np.empty(0)

    def add(self, S: Columns, settled: np.ndarray, drift: np.ndarray) -> None:
        """Served slave rows (in slot order), which of them are settled, and |x_m − x_s| of each."""
        contact, f = S["contact"].astype(bool), S["f_s_true_N"]
        prev_f = f[0] if self.prev_contact is None else self.prev_f
        step = np.abs(np.diff(f, prepend=prev_f))
        before = np.r_[contact[0] if self.prev_contact is None else self.prev_contact, contact[:-1]]
        onset = contact & ~before
        self.prev_contact, self.prev_f = bool(contact[-1]), float(f[-1])
        self.served += len(f)
        self.onsets += int(onset.sum())
        self.contact_rows += int(contact.sum())
        self.all_contact &= bool(contact.all())
        if settled.any():
            self.step_settled = _largest(self.step_settled, step[settled])
        window = np.zeros(len(f), dtype=bool)
        window[:min(self.window_left, len(f))] = True
        left = self.window_left - len(f)
        for k in np.flatnonzero(onset).tolist():
            window[k:k + self.span] = True
            left = max(left, k + self.span - len(f))
        self.window_left = max(left, 0)
        if window.any():
            self.step_window = _largest(self.step_window, step[window])
        self.drift_slots = np.concatenate([self.drift_slots, S["n"]])
        self.drift = np.concatenate([self.drift, drift])
        keep = self.drift_slots > self.drift_slots[-1] - round(DRIFT_WINDOW_S / self.dt_s)
        self.drift_slots, self.drift = self.drift_slots[keep], self.drift[keep]

    def metrics(self) -> dict[str, Any]:
        permanent = self.served and self.all_contact     # permanent contact: the settled run
        step = self.step_settled if permanent else self.step_window
        return {"peak_impulse_N": step if step is not None else 0.0,
                "drift_m": float(np.mean(self.drift)) if self.drift.size else math.nan,
                "contact_fraction": self.contact_rows / self.served if self.served else 0.0,
                "contact_onsets": self.onsets}


def _largest(prev: float | None, x: np.ndarray) -> float:
    return float(np.max(x) if prev is None else np.maximum(prev, np.max(x)))


#: contact changes a run logs one by one (a chattering contact makes thousands); the rest are counted
MAX_CONTACT_EVENTS = 200
#: the processes' counters entities (:class:`tdpc_net.runtime.runfiles.CountsLog`) → role
COUNTS_PATHS = {f"/{role}/network/counts": role for role in ("master", "slave")}


class Incarnations:
    """Each master and slave process of the run (a restarted one is a new incarnation), as its
    counters rows say — the newest row is what a killed one had counted by its last block —
    and the relay's deliveries per :attr:`BUCKET_S` of run time, for the messages that died
    with a process (:func:`tdpc_net.analysis.report.network_directions`)."""

    BUCKET_S = 0.1

    def __init__(self, t0_ns: int | None):
        self.t0_ns = t0_ns
        #: role → incarnation → {"src", "first_tick", "last_tick", "sent", "received", "duplicates", "invalid"}
        self.seen: dict[str, dict[int, dict[str, int]]] = {"master": {}, "slave": {}}
        self._deliveries = {"fwd": np.zeros(0, dtype=np.int64), "bwd": np.zeros(0, dtype=np.int64)}

    def counts(self, role: str, values: np.ndarray, tick: np.ndarray) -> None:
        for row, t in zip(values.tolist(), tick.tolist()):
            k, src, sent, received, duplicates, invalid = (int(v) for v in row)
            c = self.seen[role].setdefault(k, {"src": src, "first_tick": t})
            c.update(last_tick=t, sent=sent, received=received, duplicates=duplicates, invalid=invalid)

    def delivered(self, direction: str, wall_ns: np.ndarray) -> None:
        if self.t0_ns is None or not wall_ns.size:
            return
        bucket = np.maximum((wall_ns - self.t0_ns) // int(self.BUCKET_S * 1e9), 0)
        counts = np.bincount(bucket)
        have = self._deliveries[direction]
        if len(counts) > len(have):
            have = np.concatenate([have, np.zeros(len(counts) - len(have), dtype=np.int64)])
        have[:len(counts)] += counts
        self._deliveries[direction] = have

    def deliveries_between(self, direction: str, a_s: float, b_s: float | None) -> int:
        """Deliveries in the buckets that overlap run time [a_s, b_s) (b_s None: to the end)."""
        have = self._deliveries[direction]
        lo = int(a_s / self.BUCKET_S)
        hi = len(have) if b_s is None else int(np.ceil(b_s / self.BUCKET_S))
        return int(have[lo:hi].sum())


class RunSummary(NullRecorder):
    """The recorder that computes a run's summary (see the module docstring).

    Parameters
    ----------
    scenario : the run's.
    playout_ticks : D, the slave's playout delay.
    present : the entities of the recording (``tdpc-net report``: an older file may lack some,
        :data:`tdpc_net.io.entities.FILLED`); None: every one.
    out : where the streams that need both sides and the safe-state events go, or None.
    t0_ns : the grid start on the realtime clock, for the events' ``wall`` timeline.
    relay : the run has a relay (a real-time run) whose delays the round trip is checked against
        (:class:`tdpc_net.analysis.round_trip.RoundTrip`).
    """

    pending = False

    def __init__(self, scenario: Scenario, *, playout_ticks: int, present: set[str] | None = None,
                 out: RunRecorder | None = None, t0_ns: int | None = None, relay: bool = True):
        sc = self.sc = scenario
        self.dt_s, self.dt_ns, self.D = sc.timing.dt_s, sc.dt_ns, int(playout_ticks)
        self.controller = catalog.info(sc.controller.name)
        self.settle_s = sc.metrics.settle_s
        self.rows = {role: TickRows(role, present) for role in ("master", "slave")}
        self.out = out
        self.documents: dict[str, str] = {}
        self.linear = has_true_model(sc)
        # per side, as the rows come
        self.n_rows = {"master": 0, "slave": 0}
        self.finite = True
        self.peak = {"v_m": 0.0, "v_s": 0.0, "v_cmd": 0.0, "f_pc": 0.0, "v_pc_m": 0.0, "v_pc_s": 0.0}
        self.levels = {"master": level_segments(sc.n_ticks), "slave": level_segments(sc.n_ticks)}
        self.horizon = count_segments(sc.n_ticks)
        self.min_W_plus = 0.0
        self.min_W_slave = 0.0
        self.last: dict[str, float] = {}
        self.theta: list[float] | None = None
        self.K_last: float | None = None
        self.cases = np.zeros(8, dtype=np.int64)           # case −1 … 6 at index case + 1
        self.case_min: dict[int, float | None] = {c: None for c in range(1, 7)}
        self.clipped = self.guarded = self.slave_pc_ticks = 0
        self.E_m = SeqSum()
        self.chatter = StreamingChatter(self.dt_s, self.settle_s)
        self.safe = {r: SafeEvents(r, out, self.dt_ns, t0_ns) for r in ("master", "slave")}
        self.contact_events = ContactEvents(out, self.dt_ns, t0_ns)
        # the joins
        self.master_by_slot = Keyed()     # E_m sum, v_m, f_hat, x_m of tick n, for the slave's slot n
        self.slave_rows = Fifo()          # slave rows waiting for the master's of their slot
        self.f_s_by_slot = Keyed()        # the slave's true f_s by slot, for force transparency
        self.shown = Fifo()               # master rows waiting for the slave's f_s of the slot that made f_md
        self.tick_m, self.tick_s = Keyed(), Keyed()   # by tick, for the continuous net energy and θ_true
        self.min_E_cont = (0.0, 0.0)      # the lowest continuous net energy and its time [s]
        self.round_trip = RoundTrip(self.dt_ns, self.D) if relay else None
        self.relay_error_us: dict[str, LogHistogram] = {}
        self.last_slot = {"master": -1, "slave": -1}
        # served slots
        self.E_s = SeqSum()
        self.min_W_true = 0.0
        self.final_W_true = 0.0
        self.track, self.track_settled = SeqSum(), SeqSum()
        self.pred, self.pred_settled = SeqSum(), SeqSum()
        self.force, self.force_settled = SeqSum(), SeqSum()
        self.contact = Contact(self.dt_s)
        self.lag = {"newest": LogHistogram(1e-6, 1e6), "oldest": LogHistogram(1e-6, 1e6)}
        self.processes = Incarnations(t0_ns)

    def started(self, t0_ns: int) -> None:
        """The grid start on the realtime clock (known once the run starts): the events' ``wall``,
        the relay's deliveries' run time."""
        for events in self.safe.values():
            events.t0_ns = t0_ns
        self.contact_events.t0_ns = t0_ns
        self.processes.t0_ns = t0_ns

    # -- the recorder interface ------------------------------------------------------------
    def names(self, path: str, names: Iterable[str]) -> None:
        for rows in self.rows.values():
            if rows.owns(path):
                rows.names(path, names)

    def document(self, path: str, text: str, *, markdown: bool = False) -> None:
        self.documents[path] = text

    def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None,
              slot: np.ndarray | None = None, time_ns: np.ndarray | None = None,
              wall_ns: np.ndarray | None = None) -> None:
        if not len(values):
            return
        values = np.asarray(values, dtype=np.float64)
        for role, rows in self.rows.items():
            if rows.owns(path):
                if tick is None:
                    raise ValueError(f"{path}: a block of {role} records without its tick timeline")
                rows.add(path, values, tick)
                self._advance()
                return
        if path.startswith("/relay/") and path.endswith("/delay"):
            self._relay(path.split("/")[2], values, np.asarray(time_ns, dtype=np.int64))
            self._advance()
        elif path.startswith("/relay/") and path.endswith("/message") and wall_ns is not None:
            self.processes.delivered(path.split("/")[2], np.asarray(wall_ns, dtype=np.int64))
        elif path in COUNTS_PATHS:
            self.processes.counts(COUNTS_PATHS[path], values, np.asarray(tick, dtype=np.int64))
        elif path == LIVE_LAG:
            self.lag["newest"].add(np.maximum(values[:, 0], 0.0))
            self.lag["oldest"].add(np.maximum(values[:, 1], 0.0))

    # -- rows as they complete ---------------------------------------------------------------
    def _advance(self, *, final: bool = False) -> None:
        M = self.rows["master"].take(final=final)
        if n_rows(M):
            self._master(M)
        S = self.rows["slave"].take(final=final)
        if n_rows(S):
            self._slave(S)
        self._resolve(final=final)

    def _finite(self, cols: Columns) -> None:
        if self.finite:
            self.finite = all(bool(np.all(np.isfinite(v))) for k, v in cols.items() if k not in NOT_MOTION)

    def _master(self, M: Columns) -> None:
        self.n_rows["master"] += n_rows(M)
        self._finite(M)
        p = self.peak
        p["v_m"], p["v_cmd"] = _peak(p["v_m"], M["v_m_mps"]), _peak(p["v_cmd"], M["v_cmd_mps"])
        p["f_pc"], p["v_pc_m"] = _peak(p["f_pc"], M["f_pc_N"]), _peak(p["v_pc_m"], M["v_pc_mps"])
        self.levels["master"].add(M["v_m_mps"])
        self.horizon.add(M["horizon"])
        case = M["case"]
        self.cases += np.bincount(np.clip(case, -1, 6) + 1, minlength=8)[:8]
        for c in np.unique(case[case >= 1]).tolist():
            lowest, before = np.min(M["W_table_J"][case == c]), self.case_min[c]
            self.case_min[c] = float(lowest if before is None else np.minimum(before, lowest))
        self.clipped += int(np.sum(M["clipped"]))
        self.guarded += int(np.sum(M["guarded"]))
        self.min_W_plus = _min0(self.min_W_plus, M["W_plus_J"])
        self.last.update(W_plus_J=float(M["W_plus_J"][-1]), E_in_m_J=float(M["E_in_m_J"][-1]))
        self.theta = [float(M[f][-1]) for f in THETA_FIELDS]
        self.safe["master"].add(M["n"], M["safe"])
        n = M["n"]
        self.last_slot["master"] = int(n[-1])
        E_m_sum = self.E_m.add(M["f_m_N"] * M["v_m_mps"])
        self.master_by_slot.extend(n, {"E_m_sum": E_m_sum, "v_m_mps": M["v_m_mps"], "f_hat_N": M["f_hat_N"],
                                       "x_m_m": M["x_m_m"]})
        self.shown.extend({"made_by": M["W_true_n"] + 1, "f_m_N": M["f_m_N"], "safe": M["safe"], "t_s": M["t_s"]})
        if self.round_trip is not None:
            self.round_trip.master(n, M["horizon"], M["safe"])
        self.tick_m.extend(n, {"E_m_cont_J": M["E_m_cont_J"], **{f: M[f] for f in THETA_FIELDS}})

    def _slave(self, S: Columns) -> None:
        self.n_rows["slave"] += n_rows(S)
        self._finite(S)
        p = self.peak
        p["v_s"], p["v_pc_s"] = _peak(p["v_s"], S["v_s_mps"]), _peak(p["v_pc_s"], S["v_pc_slave_mps"])
        self.slave_pc_ticks += int(np.sum(S["v_pc_slave_mps"] != 0.0))
        self.levels["slave"].add(S["v_s_mps"])
        self.chatter.add(S["v_s_mps"])
        if self.controller.slave_observer:
            self.min_W_slave = _min0(self.min_W_slave, S["W_slave_J"])
        self.K_last = float(S["K_env_Npm"][-1])
        self.safe["slave"].add(S["m"], S["safe"])
        self.contact_events.add(S["m"], S["contact"])
        n = S["n"]
        self.last_slot["slave"] = int(n[-1])
        self.slave_rows.extend({f: S[f] for f in ("n", "f_s_true_N", "v_sd_mps", "v_s_mps", "contact",
                                                  "x_s_m", "x_s_meas_m")})
        mine = n >= 0
        self.f_s_by_slot.extend(n[mine], {"f_s_true_N": S["f_s_true_N"][mine]})
        self.tick_s.extend(S["m"], {"E_s_cont_J": S["E_s_cont_J"], "K_env_Npm": S["K_env_Npm"]})

    def _relay(self, direction: str, values: np.ndarray, time_ns: np.ndarray) -> None:
        profile, applied = values[:, 0], values[:, 1]
        err = self.relay_error_us.setdefault(direction, LogHistogram(1e-3, 1e9))
        err.add(np.abs(applied - profile) * 1e6)
        if self.round_trip is not None:
            self.round_trip.delivered(direction, time_ns, applied)

    # -- the joins --------------------------------------------------------------------------
    @np.errstate(over="ignore", invalid="ignore")   # a diverged run's figures are inf or NaN: said, not warned
    def _resolve(self, *, final: bool) -> None:
        self._by_slot(final)
        self._force(final)
        self._round_trip(final)
        self._by_tick(final)

    def _by_slot(self, final: bool) -> None:
        if not len(self.slave_rows):
            return
        S = self.slave_rows.take_while(np.ones(len(self.slave_rows), bool) if final
                                       else self.slave_rows.rows["n"] <= self.last_slot["master"])
        if not n_rows(S):
            return
        last_n = int(S["n"][-1])
        found, i = self.master_by_slot.lookup(S["n"])
        served = found & (S["n"] >= 0)
        S, i = select(S, served), i[served]
        M = {k: v[i] for k, v in self.master_by_slot.cols.items()}
        self.master_by_slot.drop_below(last_n + 1)
        if not n_rows(S):
            return
        slots = S["n"]
        dt = self.dt_s
        E_s = self.E_s.add(S["f_s_true_N"] * S["v_sd_mps"])
        W_true = dt * M["E_m_sum"] - dt * E_s           # metrics.network_energy, slot by slot
        self.min_W_true = _min0(self.min_W_true, W_true)
        self.final_W_true = float(W_true[-1])
        settled = slots * dt >= self.settle_s
        e = S["v_s_mps"] - M["v_m_mps"]
        self.track.add(e * e)
        self.track_settled.add((e * e)[settled])
        if self.controller.predicts:
            e = M["f_hat_N"] - S["f_s_true_N"]
            self.pred.add(e * e)
            self.pred_settled.add((e * e)[settled])
        self.contact.add(S, settled, np.abs(M["x_m_m"] - S["x_s_m"]))
        if self.out is not None:
            out, time_ns = self.out, slots * self.dt_ns
            out.names("/run/energy/W_true", ["W_true_J"])
            out.queue("/run/energy/W_true", W_true[:, None], slot=slots, time_ns=time_ns)
            out.names("/run/environment/position", ["x_m_m", "x_s_m", "x_s_meas_m"])
            out.queue("/run/environment/position", np.column_stack([M["x_m_m"], S["x_s_m"], S["x_s_meas_m"]]),
                      slot=slots, time_ns=time_ns)

    def _force(self, final: bool) -> None:
        if not len(self.shown):
            return
        made_by = self.shown.rows["made_by"]
        M = self.shown.take_while(np.ones(len(made_by), bool) if final else made_by <= self.last_slot["slave"])
        if not n_rows(M):
            return
        found, i = self.f_s_by_slot.lookup(M["made_by"])
        shown = found & (M["made_by"] >= 0) & ~M["safe"]
        f_err = M["f_m_N"][shown] - self.f_s_by_slot.cols["f_s_true_N"][i[shown]] if shown.any() else np.empty(0)
        known = np.isfinite(f_err)
        self.force.add(np.square(f_err[known]))
        self.force_settled.add(np.square(f_err[known & (M["t_s"][shown] >= self.settle_s)]))
        self.f_s_by_slot.drop_below(int(M["made_by"][-1]))

    def _round_trip(self, final: bool) -> None:
        if self.round_trip is None:
            return
        rt = self.round_trip.resolve(final=final)
        if self.out is not None and n_rows(rt):
            self.out.names("/run/network/round_trip", ROUND_TRIP_FIELDS)
            self.out.queue("/run/network/round_trip", np.column_stack([rt[f] for f in ROUND_TRIP_FIELDS]),
                           tick=rt["n"], time_ns=rt["n"] * self.dt_ns)

    def _by_tick(self, final: bool) -> None:
        hi = max(self.tick_m.key[-1] if len(self.tick_m.key) else -1,
                 self.tick_s.key[-1] if len(self.tick_s.key) else -1) if final else \
            min(self.tick_m.key[-1] if len(self.tick_m.key) else -1,
                self.tick_s.key[-1] if len(self.tick_s.key) else -1)
        if hi < 0:
            return
        m_keys = self.tick_m.key[self.tick_m.key <= hi]
        found, i = self.tick_s.lookup(m_keys)
        tick = m_keys[found]
        if len(tick):
            Mi = np.flatnonzero(found)
            Sm, Ss = self.tick_m.cols, self.tick_s.cols
            time_ns = tick * self.dt_ns
            net = Sm["E_m_cont_J"][Mi] - Ss["E_s_cont_J"][i[found]]
            lowest = np.minimum.accumulate(np.r_[self.min_E_cont[0], net])[1:]   # the verdict's line
            self.min_E_cont = metrics.lower(self.min_E_cont, metrics.lowest(tick, net, self.dt_s))
            if self.out is not None:
                self.out.names("/run/energy/continuous_net", ["E_cont_net_J", "lowest_E_cont_J"])
                self.out.queue("/run/energy/continuous_net", np.column_stack([net, lowest]), tick=tick,
                               time_ns=time_ns)
                if self.linear:
                    self._theta_true(self.out, tick, time_ns, np.column_stack([Sm[f][Mi] for f in THETA_FIELDS]),
                                     Ss["K_env_Npm"][i[found]])
        self.tick_m.drop_below(hi + 1)
        self.tick_s.drop_below(hi + 1)

    def _theta_true(self, out: RunRecorder, tick: np.ndarray, time_ns: np.ndarray, theta: np.ndarray,
                    K: np.ndarray) -> None:
        """θ_true and ‖θ − θ_true‖/‖θ_true‖ per tick (identification.rel_error, row by row)."""
        true = np.empty((len(tick), 6))
        for k in np.unique(K):
            true[K == k] = scenario_theta(self.sc, float(k))
        err = np.linalg.norm(theta - true, axis=1) / np.linalg.norm(true, axis=1)
        out.names("/run/estimator/theta_true", THETA_TRUE_FIELDS)
        out.queue("/run/estimator/theta_true", true, tick=tick, time_ns=time_ns)
        out.names("/run/estimator/theta_error", ["theta_rel_error"])
        out.queue("/run/estimator/theta_error", err[:, None], tick=tick, time_ns=time_ns)

    # -- the end ---------------------------------------------------------------------------
    def finish(self) -> None:
        """Every row left (the children have ended, or the file is read): joins resolve with what came."""
        self._advance(final=True)
        self.contact_events.finish()

    def metrics(self, *, profile: str | None, counts: dict[str, int], final_E_m_cont_J: float,
                final_E_s_cont_J: float) -> dict[str, Any]:
        """The metrics of :func:`tdpc_net.metrics.compute`, from the stream (after :meth:`finish`)."""
        sc, p = self.sc, self.peak
        E_in_m = self.last.get("E_in_m_J", 0.0)
        bound = passive_bound_J(E_in_m, floor_J=sc.metrics.passive_floor_J, fraction=sc.metrics.passive_fraction)
        min_W = self.min_W_plus if not self.controller.slave_observer else min(self.min_W_plus, self.min_W_slave)
        final_E_cont = float(final_E_m_cont_J - final_E_s_cont_J)
        end = np.array([self.last_slot["master"] + 1]), np.array([final_E_cont])   # the run's end
        min_E_cont, t_min_E_cont = metrics.lower(self.min_E_cont, metrics.lowest(*end, self.dt_s))
        half = self.n_rows["master"] // 2
        horizon = counted_median(self.horizon.between(half, self.n_rows["master"]))
        return {
            **run_keys(sc, profile=profile, playout_ticks=self.D),
            "round_trip_ticks": int(horizon) if math.isfinite(horizon) else 0,
            **self._stability(final_E_m_cont_J - final_E_s_cont_J),
            "min_W_J": min_W,
            "final_W_J": self.last.get("W_plus_J", math.nan),
            "min_W_true_J": self.min_W_true,
            "E_in_m_J": E_in_m,
            "passive_bound_J": bound,
            **metrics.passivity(min_W_true_J=self.min_W_true, min_E_cont_J=min_E_cont, bound_J=bound),
            "final_W_true_J": self.final_W_true,
            "min_E_cont_J": min_E_cont,
            "min_E_cont_t_s": t_min_E_cont,
            "final_E_cont_J": final_E_cont,
            "final_E_m_cont_J": float(final_E_m_cont_J),
            "final_E_s_cont_J": float(final_E_s_cont_J),
            "rms_track_mps": self.track.rms(),
            "rms_track_settled_mps": self.track_settled.rms(),
            "rms_f_pred_N": self.pred.rms() if self.controller.predicts else math.nan,
            "rms_f_pred_settled_N": self.pred_settled.rms() if self.controller.predicts else math.nan,
            "rms_force_transparency_N": self.force.rms(),
            "rms_force_transparency_settled_N": self.force_settled.rms(),
            "chatter_mps": self.chatter.value(),
            **self.contact.metrics(),
            "theta_rel_error": self._theta_error(),
            "peak_f_pc_N": p["f_pc"],
            "peak_v_pc_mps": max(p["v_pc_m"], p["v_pc_s"]),
            "pc_activations": int(self.cases[2:].sum()) + self.slave_pc_ticks,
            **self._cases(),
            "network": dict(counts),
        }

    def _stability(self, final_E_cont: float) -> dict[str, Any]:
        sc, p = self.sc, self.peak
        a = sc.operator.amplitude_mps if sc.operator.excitation == "sine" else p["v_cmd"]
        bound = sc.metrics.stable_v_factor * a + sc.metrics.stable_v_floor_mps
        n = min(self.n_rows.values())
        q = max(n // 4, 1)

        def level(role: str, lo: int, hi: int) -> float:
            parts = self.levels[role].between(lo, hi)
            if not parts or not sum(h.n for h in parts):
                return 0.0
            return parts[0].merged(parts[1:]).percentile(99.0)
        second = max(level(r, q, 2 * q) for r in self.levels)
        last = max(level(r, n - q, n) for r in self.levels)
        growth = last / max(second, a, 1e-12) if self.finite else math.nan
        stable = (self.finite and math.isfinite(final_E_cont) and max(p["v_m"], p["v_s"]) <= bound
                  and growth <= sc.metrics.stable_growth_max)
        return {"stable": bool(stable), "peak_v_m_mps": p["v_m"], "peak_v_s_mps": p["v_s"],
                "stable_v_bound_mps": bound, "v_growth_last_vs_second_quarter": float(growth)}

    def _theta_error(self) -> float | None:
        if not self.linear or self.theta is None:
            return None
        K = self.K_last if self.K_last is not None else self.sc.environment.K
        return rel_error(self.theta, scenario_theta(self.sc, K))

    def _cases(self) -> dict[str, Any]:
        counts: dict[str, int] = {str(c): int(self.cases[c + 1]) for c in range(1, 7)}
        counts["clipped_negative_alpha"] = self.clipped
        counts["unmatched_negative_W"] = int(self.cases[0])
        counts["guarded"] = self.guarded
        residual = {str(c): v for c, v in self.case_min.items()}
        return {"case_counts": counts, "case_min_residual_W_J": residual}

    def relay_delay_error_us(self) -> dict[str, dict[str, float]]:
        """|applied − profile delay| p50, p99, max per direction [µs]."""
        return {d: self.relay_error_us[d].summary() for d in ("fwd", "bwd") if d in self.relay_error_us}

    def round_trip_summary(self) -> dict[str, Any] | None:
        """The master's round-trip estimate against the relay's delays (:meth:`RoundTrip.summary`);
        None without a relay."""
        if self.round_trip is None or not self.relay_error_us:
            return None
        return self.round_trip.summary()

    def live_lag_s(self) -> dict[str, Any] | None:
        """How far behind the run the launcher's stream was at its polls: p50, p99, max [s]."""
        if self.lag["newest"].n == 0:
            return None
        return {"newest": self.lag["newest"].summary(), "oldest": self.lag["oldest"].summary(),
                "polls": self.lag["newest"].n}
