"""The streaming summary against the whole-run metrics, and independent of how its stream is cut."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tdpc_net import metrics, profiles
from tdpc_net.analysis.rows import TickRows
from tdpc_net.analysis.run_summary import RunSummary, SeqSum
from tdpc_net.analysis.segments import Segments, count_segments, counted_median, planned_edges
from tdpc_net.histogram import LogHistogram, SignedLogHistogram
from tdpc_net.io.entities import FIELDS, GROUPS
from tdpc_net.io.readback import RecordedBuilder
from tdpc_net.scenario import Scenario, load
from tdpc_net.simulator import simulate

#: figures a sketch or a summation order may move, and by how much (relative): docs/metrics.md
SKETCHED = {"v_growth_last_vs_second_quarter": 0.0117,   # a 1.16 % bin of the level's histogram
            "chatter_mps": 1e-9}                          # the zero-phase filter over overlapping blocks
SUMMED = ("rms_",)                                        # a running sum, not numpy's pairwise one


def feed(rs: RunSummary, result, rng: np.random.Generator) -> None:
    """Both sides' records, each entity cut at its own random points, the blocks interleaved."""
    blocks = []
    for role, cols in (("master", result.master), ("slave", result.slave)):
        table = np.column_stack([np.asarray(cols[f], dtype=np.float64) for f in FIELDS[role]])
        tick = table[:, FIELDS[role].index("n" if role == "master" else "m")].astype(np.int64)
        for g in GROUPS[role]:
            rs.names(g.path, g.fields)
            idx = [FIELDS[role].index(f) for f in g.fields]
            cuts = np.unique(np.r_[0, rng.integers(1, len(table), size=rng.integers(1, 40)), len(table)])
            # when each block comes: late by up to 300 rows, but an entity's blocks in order
            when = np.maximum.accumulate(cuts[:-1] + rng.integers(0, 300, size=len(cuts) - 1))
            blocks += [(w, g.path, table[a:b][:, idx], tick[a:b]) for w, a, b in zip(when, cuts[:-1], cuts[1:])]
    for _, path, values, tick in sorted(blocks, key=lambda b: b[:2]):
        rs.queue(path, values, tick=tick)
    rs.finish()


def streamed(result, seed: int) -> dict:
    rs = RunSummary(result.scenario, playout_ticks=result.playout_ticks, relay=False)
    feed(rs, result, np.random.default_rng(seed))
    return rs.metrics(profile=result.profile, counts=result.counts, final_E_m_cont_J=result.final_E_m_cont_J,
                      final_E_s_cont_J=result.final_E_s_cont_J)


def differences(streaming: dict, exact: dict) -> list[str]:
    bad = []
    for key, want in exact.items():
        got = streaming[key]
        if isinstance(want, float) and isinstance(got, float) and math.isnan(want) and math.isnan(got):
            continue
        tol = SKETCHED.get(key, 1e-12 if key.startswith(SUMMED) else 0.0)
        if tol and isinstance(want, float):
            if not got == pytest.approx(want, rel=tol, abs=1e-300):
                bad.append(f"{key}: {got!r} vs {want!r}")
        elif got != want:
            bad.append(f"{key}: {got!r} vs {want!r}")
    return bad


RUNS = [("paper", None, {"timing.duration_s": 20.0}),
        ("paper", "lossy", {"timing.duration_s": 20.0, "controller.name": "ptdpc-deriv"}),
        ("wall-contact", None, {"timing.duration_s": 12.0, "controller.name": "ptdpc-anchored"}),
        ("noisy-sensor", "jitter", {"timing.duration_s": 12.0, "controller.name": "tdpn"}),
        ("stiffness-step", None, {"timing.duration_s": 15.0, "controller.name": "wave"})]


@pytest.mark.parametrize("name,profile,overrides", RUNS, ids=[f"{r[0]}-{r[1]}-{r[2].get('controller.name', 'ptdpc-anchored')}"
                                                               for r in RUNS])
def test_the_streamed_metrics_are_the_whole_run_s_within_their_sketches(name, profile, overrides):
    sc = load(name).with_overrides(overrides)
    result = simulate(sc, profile=profiles.load(profile) if profile else None)
    exact = metrics.compute(result)
    first, second = streamed(result, 1), streamed(result, 2)
    assert json.dumps(first) == json.dumps(second)
    assert list(first) == list(exact)
    assert differences(first, exact) == []


def test_a_block_cut_anywhere_gives_the_same_bits():
    sc = Scenario().with_overrides({"timing.duration_s": 25.0})     # chatter over three 8 s blocks
    result = simulate(sc, profile=profiles.load("lossy"))
    runs = [streamed(result, seed) for seed in (3, 4, 5)]
    assert json.dumps(runs[0]) == json.dumps(runs[1]) == json.dumps(runs[2])


def test_streaming_chatter_agrees_with_the_zero_phase_filter_over_the_whole_run():
    rng = np.random.default_rng(7)
    dt = 1e-3
    t = np.arange(40_000) * dt
    v = 0.1 * np.sin(2 * np.pi * 2 * t) + 0.01 * rng.standard_normal(t.size) + 0.02 * np.sin(2 * np.pi * 40 * t)
    exact = metrics.chatter(v, dt, 5.0)
    for cut in (1, 997, 40_000):
        ch = metrics.StreamingChatter(dt, 5.0)
        for a in range(0, v.size, cut if cut > 1 else 1234):
            ch.add(v[a:a + (cut if cut > 1 else 1234)])
        assert ch.value() == pytest.approx(exact, rel=1e-9)
    short = metrics.StreamingChatter(dt, 5.0)        # shorter than a block and its pads: filtered whole
    short.add(v[:9000])
    assert short.value() == metrics.chatter(v[:9000], dt, 5.0)
    nothing = metrics.StreamingChatter(dt, 5.0)
    nothing.add(v[:4000])                            # nothing after settle_s
    assert math.isnan(nothing.value()) and math.isnan(metrics.chatter(v[:4000], dt, 5.0))


def test_seqsum_adds_in_order_whatever_the_batches():
    x = np.random.default_rng(1).standard_normal(10_001)
    a, b = SeqSum(), SeqSum()
    a.add(x)
    for part in np.array_split(x, 37):
        b.add(part)
    assert a.total == b.total == float(np.cumsum(x)[-1]) and a.n == b.n == x.size


def test_segments_cut_a_run_that_ends_as_planned_exactly_where_the_whole_run_metric_does():
    n = 10_007
    edges = planned_edges(n)
    q = n // 4
    assert {0, q, 2 * q, n // 2, n - q, n} <= set(edges.tolist()) and len(edges) <= 70
    horizon = np.random.default_rng(2).integers(200, 260, size=n)
    seg = count_segments(n)
    for part in np.array_split(horizon, 13):
        seg.add(part)
    assert counted_median(seg.between(n // 2, n)) == np.median(horizon[n // 2:])
    levels = Segments(n, lambda: LogHistogram(1e-9, 1e3), lambda h, v: h.add(np.abs(v)))
    v = np.random.default_rng(3).standard_normal(n)
    levels.add(v)
    parts = levels.between(n - q, n)
    assert sum(h.n for h in parts) == q
    p99 = parts[0].merged(parts[1:]).percentile(99)
    assert np.percentile(np.abs(v[n - q:]), 99) <= p99 <= 1.0117 * np.percentile(np.abs(v[n - q:]), 99)
    # a run stopped early is cut at the nearest edge
    early = levels.between(3000 // 4, 2 * (3000 // 4))
    assert abs(sum(h.n for h in early) - 3000 // 4) <= 2 * n // 128


def test_the_signed_histogram_brackets_numpy_s_percentiles():
    x = np.random.default_rng(4).normal(0.3, 1.0, 20_000)
    x[:50] = 0.0
    h = SignedLogHistogram()
    for part in np.array_split(x, 7):
        h.add(part)
    for q in (1, 10, 50, 90, 99):
        exact = np.percentile(x, q, method="higher")
        got = h.percentile(q)
        assert abs(got - exact) <= 0.0117 * abs(exact) + 1e-6, q
    assert h.min == x.min() and h.max == x.max() and h.n == x.size
    with pytest.raises(ValueError, match="finite"):
        h.add(np.array([np.nan]))


def test_ticks_only_some_entities_have_are_left_out_and_counted():
    rows = TickRows("slave")
    groups = GROUPS["slave"]
    for g in groups:                                   # ticks 0–9 in every entity
        rows.add(g.path, np.zeros((10, len(g.fields))), np.arange(10))
    for g in groups[:3]:                               # 10–14 in three only: the writer was killed
        rows.add(g.path, np.zeros((5, len(g.fields))), np.arange(10, 15))
    for g in groups:                                   # its successor's
        rows.add(g.path, np.ones((5, len(g.fields))), np.arange(20, 25))
    got = rows.take(final=True)
    assert got["m"].tolist() == [*range(10), *range(20, 25)] and rows.incomplete == 5


def test_an_entity_a_recording_lacks_is_filled_or_named():
    present = {g.path for g in GROUPS["slave"]} - {"/slave/environment/contact"}
    rows = TickRows("slave", present)
    for g in GROUPS["slave"]:
        if g.path in present:
            rows.add(g.path, np.ones((3, len(g.fields))), np.arange(3))
    assert rows.take()["contact"].tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="recording has no /slave/velocity"):
        TickRows("slave", present - {"/slave/velocity"})


def test_what_it_keeps_does_not_grow_with_the_run():
    """A long run fed as the launcher feeds it (5 s polls): the rows it holds stay those of a few polls."""
    sc = Scenario().with_overrides({"timing.duration_s": 120.0})
    result = simulate(sc, profile=profiles.load("paper"))
    out = RecordedBuilder()
    rs = RunSummary(sc, playout_ticks=result.playout_ticks, relay=False, out=out)
    poll = 500                                          # 5 s at 10 ms
    held = []
    tables = {role: np.column_stack([np.asarray(cols[f], dtype=np.float64) for f in FIELDS[role]])
              for role, cols in (("master", result.master), ("slave", result.slave))}
    for a in range(0, sc.n_ticks, poll):
        for role, table in tables.items():
            tick = np.arange(a, min(a + poll, len(table)))
            for g in GROUPS[role]:
                rs.queue(g.path, table[tick][:, [FIELDS[role].index(f) for f in g.fields]], tick=tick)
        held.append(len(rs.master_by_slot.key) + len(rs.slave_rows) + len(rs.shown) + len(rs.tick_m.key)
                    + len(rs.tick_s.key) + rs.contact.drift.size + rs.chatter._buf.size)
    rs.finish()
    assert max(held) <= 4 * poll + 2 * rs.chatter.block
    assert max(held[len(held) // 2:]) <= max(held[:len(held) // 2]) + poll
    assert len(out.build().series["/run/energy/W_true"]["W_true_J"]) == len(result.slave["n"]) - result.playout_ticks


class _Events:
    def __init__(self):
        self.texts: list[tuple[int, str]] = []

    def event(self, text: str, *, level: str, time_ns: int, wall_ns: int | None = None) -> None:
        self.texts.append((time_ns, text))


def test_contacts_made_and_left_are_events_and_a_chattering_contact_is_counted_past_the_cap():
    from tdpc_net.analysis.run_summary import MAX_CONTACT_EVENTS, ContactEvents

    out = _Events()
    events = ContactEvents(out, dt_ns=10_000_000, t0_ns=None)
    contact = np.zeros(1000, dtype=bool)
    contact[100:300] = True                       # made at 100, left at 300 ...
    contact[500:] = np.arange(500) % 2 == 0       # ... then chattering from tick 500: 500 changes
    for lo in range(0, 1000, 64):                 # in blocks, as the rows come
        events.add(np.arange(lo, min(lo + 64, 1000)), contact[lo:lo + 64])
    events.finish()
    assert out.texts[:2] == [(1_000_000_000, "slave: contact made at tick 100"),
                             (3_000_000_000, "slave: contact left at tick 300")]
    assert len(out.texts) == MAX_CONTACT_EVENTS + 1 and out.texts[2][1] == "slave: contact made at tick 500"
    assert out.texts[-1][1] == f"slave: {502 - MAX_CONTACT_EVENTS} more contact changes, not logged one by one (502 in all)"


def test_a_contact_from_the_first_tick_on_is_no_event():
    out = _Events()
    from tdpc_net.analysis.run_summary import ContactEvents

    events = ContactEvents(out, dt_ns=10_000_000, t0_ns=None)
    events.add(np.arange(100), np.ones(100))      # the spring–damper: touching throughout
    events.finish()
    assert out.texts == []
