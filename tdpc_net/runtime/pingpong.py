"""The transport's own limit, for ``tdpc-net bench --realtime``: a Zenoh put → receive round trip.

Two processes on loopback, as a run's are: this module as a script echoes every
sample of ``<key>/ping`` back on ``<key>/pong`` (a put in the subscriber's callback), and
:func:`probe` puts a frame of a run's size once per tick, paced as the loops are,
and spins on its channel until the echo is back.  Half the round trip is the
least a message of the run can take from one process to the next here.
"""

from __future__ import annotations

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


def echo(port: int, key: str, seconds: float) -> None:
    """The echo side: every ping back as a pong from Zenoh's receiving thread, for ``seconds``."""
    with _session([f"tcp/127.0.0.1:{port}"], []) as s:
        pub = transport.publisher(s, f"{key}/pong")
        sub = s.declare_subscriber(f"{key}/ping", lambda sample: pub.put(sample.payload.to_bytes()))
        print("ready", flush=True)
        time.sleep(seconds)
        sub.undeclare()


def probe(*, n: int = 2000, dt_s: float = 0.001, payload_bytes: int = 90) -> dict[str, Any]:
    """Round trips [µs] of ``n`` puts, one per ``dt_s``: p50, p99, max; and the put's own cost."""
    port = transport.free_ports(1)[0]
    key = f"tdpc-bench/{port}"
    child = subprocess.Popen([sys.executable, "-P", "-m", "tdpc_net.runtime.pingpong", str(port), key,
                              str(n * dt_s + 10)], stdout=subprocess.PIPE, text=True)
    try:
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError("the ping-pong echo did not start")
        with _session(transport.DEFAULT_LISTEN, [f"tcp/127.0.0.1:{port}"]) as s:
            pub = transport.publisher(s, f"{key}/ping")
            back, arrived = threading.Event(), [0]

            def pong(_sample: Any) -> None:
                arrived[0] = time.perf_counter_ns()
                back.set()
            sub = s.declare_subscriber(f"{key}/pong", pong)
            frame = bytes(payload_bytes)
            while not pub.matching_status.matching:          # the echo's subscriber is known
                time.sleep(0.01)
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

    return {"n": n, "answered": len(rtt), "round_trip_us": stats(rtt), "put_us": stats(put)}


if __name__ == "__main__":
    echo(int(sys.argv[1]), sys.argv[2], float(sys.argv[3]))
