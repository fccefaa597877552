"""The master's round-trip estimate against the relay's applied delays."""

import json

import numpy as np
import pytest

from tdpc_net.io import readback

from tdpc_net.analysis import round_trip

DT_NS = 10_000_000


def by_hand(**delivered) -> round_trip.RoundTrip:
    """D = 2; master ticks 5..7 echoed slots 1, 1, 3 (k = 4, 5, 4); tick 8 in the safe state."""
    rt = round_trip.RoundTrip(DT_NS, 2)
    rt.master(np.array([4, 5, 6, 7, 8]), np.array([5, 4, 5, 4, 1]), np.array([False, False, False, False, True]))
    for direction, (time_ns, delay_s) in delivered.items():
        rt.delivered(direction, np.array(time_ns), np.array(delay_s))
    return rt


def test_estimate_expected_and_applied_by_hand():
    # slot j's backward packet is slave tick j + 2; slot 3's forward packet came twice, 13 ms and 20 ms late
    rt = by_hand(fwd=([1 * DT_NS + 5, 3 * DT_NS + 7, 3 * DT_NS + 7], [0.011, 0.020, 0.013]),
                 bwd=([3 * DT_NS, 5 * DT_NS + 3], [0.012, 0.0125]))
    out = rt.resolve(final=True)
    np.testing.assert_array_equal(out["n"], [5, 6, 7])                # tick 4 echoed nothing yet (j = −1)
    np.testing.assert_allclose(out["estimate_s"], [0.04, 0.05, 0.04])
    np.testing.assert_allclose(out["expected_s"], [0.032, 0.032, 0.0325])
    np.testing.assert_allclose(out["applied_s"], [0.023, 0.023, 0.0255])   # the least delayed copy
    s = rt.summary()
    assert s["ticks"] == 3 and s["lag_ticks_min"] == pytest.approx(0.75) and s["lag_ticks_max"] == pytest.approx(1.8)
    assert s["within_one_tick"] == pytest.approx(2 / 3)              # the held slot is a tick behind


def test_a_tick_waits_until_the_relay_has_delivered_past_its_packets():
    rt = by_hand(fwd=([1 * DT_NS, 3 * DT_NS], [0.011, 0.013]), bwd=([3 * DT_NS, 5 * DT_NS], [0.012, 0.0125]))
    assert rt.resolve() == {}                                         # a copy may still come: 1 s + 2 × 13 ms
    slack = int(np.ceil((2 * 0.013 + round_trip.SLACK_S) / 0.01))
    rt.delivered("fwd", np.array([(1 + slack) * DT_NS]), np.array([0.011]))
    rt.delivered("bwd", np.array([(3 + slack) * DT_NS]), np.array([0.011]))
    assert rt.resolve()["n"].tolist() == [5, 6]                       # slot 1's packets are past; slot 3's not
    assert rt.resolve(final=True)["n"].tolist() == [7]
    lost = by_hand(fwd=([1 * DT_NS], [0.011]))                        # no backward packet arrived: no lag
    lost.resolve(final=True)
    assert lost.summary() == {"ticks": 0}


def test_a_real_run_records_an_estimate_that_follows_the_profile_s_delay_step(demo):
    """time-varying: the backward delay steps 300 → 250 ms at 8 s; the relay really applies it
    and the master's k·ΔT follows within a tick of each backward packet's arrival."""
    d = demo("--profile", "time-varying", "--duration", "10", "--json")
    rc, out = d.finish()
    assert rc == 0, "\n".join(d.lines)
    summary = json.loads(out)
    rt_summary = summary["round_trip"]
    assert rt_summary["ticks"] > 900
    # no loss on this profile, so the lag leaves [0, 1] tick only where a process ran late: a timing
    # statistic, with a generous bound (2026-12-15: 0.941–0.984 on a machine whose bare 1 kHz loop
    # missed 0.67 % of its deadlines, either controller; 0.992–1.0 on quieter days)
    assert rt_summary["within_one_tick"] >= 0.9
    assert 0.0 <= rt_summary["lag_ticks_p50"] <= 1.0
    rec = readback.read(summary["recording"])
    s = rec.series["/run/network/round_trip"]
    t = s["@time_ns"] * 1e-9
    lag = (s["estimate_s"] - s["expected_s"]) / 0.01
    assert np.mean((lag > -0.05) & (lag < 1.05)) == pytest.approx(rt_summary["within_one_tick"], abs=0.01)
    D = summary["playout_ticks"]
    before = s["estimate_s"][(t > 2.0) & (t < 8.0)]
    after = s["estimate_s"][t > 8.7]
    # 300 ms back + D ticks of playout, then 250 ms: the step of 5 ticks is in the estimate
    assert np.median(before) == pytest.approx(D * 0.01 + 0.31, abs=0.0101)
    assert np.median(after) == pytest.approx(D * 0.01 + 0.26, abs=0.0101)
    assert np.median(s["expected_s"][t > 8.7]) == pytest.approx(D * 0.01 + 0.25, abs=0.002)
