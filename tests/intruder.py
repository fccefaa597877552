"""A peer that is not one of the run's, for tests/test_multihost.py: run as a script on a host.

It connects as a Zenoh client to ``--connect`` with ``--config`` (a certificate
or none), listens on the run's forward keys and puts valid-looking backward
frames for ``--session`` — the slave's identity forged, a budget ``E_in_J`` a
TDPN would believe — on ``--put`` keys at 200 Hz for ``--seconds``.  It prints
one JSON object when it ends (``--seconds``, or SIGTERM): whether it connected
(and to how many routers), what it put when, and how many of the run's frames it heard.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import zenoh

from tdpc_net import wire
from tdpc_net.messages import BackwardPacket

#: the identity it signs its frames with
SRC = 0x5EED


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--config")
    p.add_argument("--connect", required=True)
    p.add_argument("--session", required=True)
    p.add_argument("--put", action="append", default=[])
    p.add_argument("--seconds", type=float, default=120.0)
    args = p.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    conf = zenoh.Config.from_file(args.config) if args.config else zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("connect/timeout_ms", "15000")       # the relay may still be coming up
    conf.insert_json5("connect/exit_on_failure", "true")
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as exc:
        print(json.dumps({"connected": False, "error": str(exc)}))
        return 0
    routers = len(list(session.info.routers_zid()))
    heard = 0

    def hear(sub) -> int:                  # the run's frames, not its own (delivered to it locally)
        n = 0
        while (sample := sub.try_recv()) is not None:
            try:
                n += wire.decode(sample.payload.to_bytes(), session=args.session).src != SRC
            except wire.InvalidMessage:
                n += 1
        return n

    # the frames wait in Zenoh's channels and this loop takes them: no Python on Zenoh's threads, so
    # nothing of this script's holds Zenoh up when the session closes
    base = f"tdpc/{args.session}"
    subs = [session.declare_subscriber(f"{base}/{k}", zenoh.handlers.FifoChannel(1 << 16))
            for k in ("fwd/tx", "fwd/rx", "bwd/tx", "bwd/rx")]
    pubs = {k: session.declare_publisher(f"{base}/{k}") for k in args.put}
    sent = {k: 0 for k in args.put}
    first_ns = last_ns = None
    end = time.monotonic() + args.seconds
    seq = 0
    while time.monotonic() < end and not stop.is_set():
        now = time.time_ns()
        body = BackwardPacket(seq, 50.0, 0.0, seq - 1, 0.0, 0.0, 0.0, E_in_J=100.0)
        frame = wire.encode("bwd", args.session, seq, now, body, src=SRC)
        for k, pub in pubs.items():
            pub.put(frame)
            sent[k] += 1
        if first_ns is None:               # the test starts the run once every intruder is putting
            print("putting", file=sys.stderr, flush=True)
        first_ns = first_ns or now
        last_ns = now
        seq += 1
        heard += sum(hear(sub) for sub in subs)
        stop.wait(0.005)
    heard += sum(hear(sub) for sub in subs)
    for sub in subs:
        sub.undeclare()
    session.close()
    print(json.dumps({"connected": True, "routers": routers, "sent": sent, "first_put_ns": first_ns,
                      "last_put_ns": last_ns, "heard": heard}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
