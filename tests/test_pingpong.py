"""The transport's floors of ``bench --realtime``: real processes over real Zenoh on loopback."""

import threading

import pytest

from tdpc_net.runtime import pingpong

pytestmark = pytest.mark.realtime


def in_a_thread(fn, **kw):
    """``fn(**kw)`` on a thread of its own: its Pacer sets that thread's timer slack, not the test's"""
    out: dict = {}

    def run():
        try:
            out["result"] = fn(**kw)
        except BaseException as exc:          # raised again in the test
            out["error"] = exc
    t = threading.Thread(target=run)
    t.start()
    t.join(120)
    if "error" in out:
        raise out["error"]
    return out["result"]


def test_every_ping_comes_back_and_a_round_trip_takes_longer_than_its_put():
    r = in_a_thread(pingpong.probe, n=300, dt_s=0.002)
    # a tick whose deadline passed while it waited for a late echo is skipped and sends no ping
    assert r["n"] == 300 and r["answered"] == r["sent"] > 150
    rtt, put = r["round_trip_us"], r["put_us"]
    assert 0 < put["p50"] < rtt["p50"] <= rtt["p99"] <= rtt["max"]


def test_two_paced_processes_exchange_a_frame_a_tick_and_report_what_they_cost():
    n = 1000
    r = in_a_thread(pingpong.exchange, n=n, dt_s=0.001)
    assert len(r["sides"]) == 2
    for side, other in zip(r["sides"], r["sides"][::-1]):
        # a frame a tick, but for missed deadlines; every frame of the other side but those
        # still in flight at its end
        assert side["sent"] == round(n * (1 - side["missed_fraction"]))
        assert other["sent"] - 20 <= side["received"] <= other["sent"], (side, other)
        assert 0.0 < side["cpu_share"] < 2.0          # every thread of the process: ≤ 2 cores here
        assert side["period_error_us"]["p50"] <= side["period_error_us"]["p99"]
