"""The transport's own limits, for ``tdpc-net bench --realtime``.

Two processes on loopback, as a run's are:

* :func:`probe`, a put → receive round trip: the script (``echo``) echoes every
  sample of ``<key>/ping`` back on ``<key>/pong`` (a put in the subscriber's
  callback), and the probe puts a frame of a run's size once per tick, paced as the
  loops are, and spins on its channel until the echo is back.  Half the round trip
  is the least a message of the run can take from one process to the next here;
* :func:`exchange`, what a paced process costs with no work: both sides tick on one
  1 kHz grid with the run's own ``Pacer``, and at each tick drain their channel
  (``transport.ChannelInbox``) and put one frame to the other, as a master and a slave
  do, with no step and no recording.  Its CPU share per process is the least a paced
  endpoint of a run can cost here.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from . import pacing, transport


def _session(listen: list[str], connect: list[str]):
    import zenoh
    return zenoh.open(transport.session_config(file=None, mode="peer", listen=listen, connect=connect,
                                               connect_timeout_ms=10_000))


def _await_match(pub: Any, timeout_s: float = 10.0) -> None:
    """Until the other process's subscriber is known to ``pub``."""
    deadline = time.monotonic() + timeout_s
    while not pub.matching_status.matching:
        if time.monotonic() > deadline:
            raise RuntimeError(f"no subscriber matched {pub.key_expr} within {timeout_s:g} s")
        time.sleep(0.01)


def echo(port: int, key: str, seconds: float) -> None:
    """The echo side: every ping back as a pong from Zenoh's receiving thread, for ``seconds``."""
    with _session([f"tcp/127.0.0.1:{port}"], []) as s:
        pub = transport.publisher(s, f"{key}/pong")
        sub = s.declare_subscriber(f"{key}/ping", lambda sample: pub.put(sample.payload.to_bytes()))
        print("ready", flush=True)
        time.sleep(seconds)
        sub.undeclare()


def probe(*, n: int = 2000, dt_s: float = 0.001, payload_bytes: int = 90) -> dict[str, Any]:
    """Round trips [µs] of a put a tick for ``n`` ticks of ``dt_s``: p50, p99, max; the put's own cost;
    how many pings were sent (a missed deadline sends none) and answered."""
    port = transport.free_ports(1)[0]
    key = f"tdpc-bench/{port}"
    child = subprocess.Popen([sys.executable, "-P", "-m", "tdpc_net.runtime.pingpong", str(port), key,
                              str(n * dt_s + 10)], stdout=subprocess.PIPE, text=True)
    out = child.stdout
    if out is None:                       # asked for with stdout=PIPE
        raise RuntimeError("the ping-pong echo has no stdout")
    try:
        if out.readline().strip() != "ready":
            raise RuntimeError("the ping-pong echo did not start")
        with _session(transport.DEFAULT_LISTEN, [f"tcp/127.0.0.1:{port}"]) as s:
            pub = transport.publisher(s, f"{key}/ping")
            back, arrived = threading.Event(), [0]

            def pong(_sample: Any) -> None:
                arrived[0] = time.perf_counter_ns()
                back.set()
            sub = s.declare_subscriber(f"{key}/pong", pong)
            frame = bytes(payload_bytes)
            _await_match(pub)                                # the echo's subscriber is known
            for _ in range(1000):                            # and its publisher knows ours: one comes back
                pub.put(frame)
                if back.wait(0.01):
                    break
            else:
                raise RuntimeError("the ping-pong echo never answered")
            time.sleep(0.05)                                 # the warm-up's other echoes
            rtt, put = [], []
            pacer = pacing.Pacer(time.monotonic_ns() + 100_000_000, round(dt_s * 1e9), n,
                                 stop=threading.Event())
            while pacer.next() is not None:
                back.clear()
                t0 = time.perf_counter_ns()
                pub.put(frame)
                put.append(time.perf_counter_ns() - t0)
                if back.wait(0.1):
                    rtt.append(arrived[0] - t0)
            sub.undeclare()
    finally:
        child.kill()
        child.wait(timeout=10)

    def stats(ns: list[int]) -> dict[str, float]:
        us = np.array(ns, dtype=np.float64) / 1e3
        return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}

    # a tick the Pacer skipped (a missed deadline) put no ping: answered is of those sent
    return {"n": n, "sent": len(put), "answered": len(rtt), "round_trip_us": stats(rtt), "put_us": stats(put)}


def _exchange_loop(pub: Any, inbox: transport.ChannelInbox, t0_mono_ns: int, dt_ns: int, n: int,
                   payload_bytes: int) -> dict[str, Any]:
    """One side of :func:`exchange`: ``n`` paced ticks of drain + put; the Pacer's summary."""
    frame, received, sent = bytes(payload_bytes), 0, 0
    pacer = pacing.Pacer(t0_mono_ns, dt_ns, n, stop=threading.Event())
    while pacer.next() is not None:
        received += len(inbox.drain())
        pub.put(frame)
        sent += 1
    return {"sent": sent, "received": received, **pacer.summary()}


def _exchange_side(port: int, key: str, n: int, dt_ns: int, payload_bytes: int) -> None:
    """The script's side of :func:`exchange`: ready once matched, the grid start from stdin."""
    with _session([f"tcp/127.0.0.1:{port}"], []) as s:
        pub = transport.publisher(s, f"{key}/b")
        inbox = transport.ChannelInbox(s, f"{key}/a")
        _await_match(pub)
        print("ready", flush=True)
        t0 = int(sys.stdin.readline())
        print(json.dumps(_exchange_loop(pub, inbox, t0, dt_ns, n, payload_bytes)), flush=True)
        inbox.undeclare()


def exchange(*, n: int = 10_000, dt_s: float = 0.001, payload_bytes: int = 90) -> dict[str, Any]:
    """Two paced processes that only exchange one frame per tick each way, for ``n`` ticks.

    Per side: frames sent and received in its loop, missed deadlines, period error and ``cpu_share``
    (every thread of the process over its loop, as a demo's processes report it).
    """
    port = transport.free_ports(1)[0]
    key = f"tdpc-bench/{port}"
    dt_ns = round(dt_s * 1e9)
    child = subprocess.Popen([sys.executable, "-P", "-m", "tdpc_net.runtime.pingpong", "exchange", str(port),
                              key, str(n), str(dt_ns), str(payload_bytes)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    out, into = child.stdout, child.stdin
    if out is None or into is None:       # asked for with PIPE
        raise RuntimeError("the exchange's other side has no stdin or stdout")
    try:
        with _session(transport.DEFAULT_LISTEN, [f"tcp/127.0.0.1:{port}"]) as s:
            pub = transport.publisher(s, f"{key}/a")
            inbox = transport.ChannelInbox(s, f"{key}/b")
            if out.readline().strip() != "ready":
                raise RuntimeError("the exchange's other side did not start")
            _await_match(pub)
            t0 = time.monotonic_ns() + 200_000_000      # one monotonic clock: the same host
            into.write(f"{t0}\n")
            into.flush()
            here = _exchange_loop(pub, inbox, t0, dt_ns, n, payload_bytes)
            there = json.loads(out.readline())
            inbox.undeclare()
    finally:
        child.kill()
        child.wait(timeout=10)
    return {"n": n, "dt_s": dt_s, "payload_bytes": payload_bytes,
            "sides": [{k: side[k] for k in ("sent", "received", "missed_fraction", "period_error_us", "cpu_share")}
                      for side in (here, there)]}


if __name__ == "__main__":
    if sys.argv[1] == "exchange":
        _exchange_side(int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6]))
    else:
        echo(int(sys.argv[1]), sys.argv[2], float(sys.argv[3]))
