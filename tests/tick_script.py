"""A scripted run of both cores through every path of a tick, as SHA-256 per recorded column.

Runs the master and slave cores directly (no simulator) through the ``jitter``
profile for each controller, with missed master deadlines (``skip``), a span in
the safe state on both sides (``safe``), a slave lost and replaced by a new
process (``slave_lost``, ``restart_at``), and missed slave deadlines.  Every
per-tick field and every forward packet is hashed as float64 bytes, so that a
refactor can be checked bit for bit — signed zeros included — against the same
script run on an older commit (``PYTHONPATH=<old checkout> python tests/tick_script.py``
prints the JSON kept in ``tests/data/ticks-<commit>.json``).  Only public API
that every version has is used.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from tdpc_net.controllers import registry
from tdpc_net import profiles
from tdpc_net.delay import DelayLine
from tdpc_net.master import MasterCore
from tdpc_net.scenario import Scenario
from tdpc_net.slave import SlaveCore

CONTROLLERS = ("none", "tdpa", "ptdpc", "ptdpc-deriv", "ptdpc-anchored", "tdpn", "wave")
N_TICKS = 700
MASTER_SKIPS = {120, 121, 122, 450}
SAFE = range(200, 231)            # both sides in the safe state
SLAVE_LOST, SLAVE_NEW = 300, 320  # the slave dies at 300, a new process starts at 320
SLAVE_SKIPS = {500, 501, 502}


def run(controller: str) -> dict[str, dict[str, str]]:
    sc = Scenario().with_overrides({"controller.name": controller})
    prof = profiles.load("jitter")
    D = profiles.playout_ticks(prof, sc.dt_ns)
    master, slave = MasterCore(sc, control=registry.master(sc)), SlaveCore(sc, D, control=registry.slave(sc))
    fwd, bwd = DelayLine(prof.sampler("forward")), DelayLine(prof.sampler("backward"))
    new_packets: set[int] = set()           # ids of the new slave process's backward packets
    restarted = False
    m_rows, s_rows, sent = [], [], []
    for m in range(N_TICKS):
        now = m * sc.dt_ns
        alive = not (SLAVE_LOST <= m < SLAVE_NEW)
        if m == SLAVE_NEW:
            slave = SlaveCore(sc, D, control=registry.slave(sc))
        if alive and m not in SLAVE_SKIPS:
            back = slave.measure(m)
            if back is not None:
                if m >= SLAVE_NEW:
                    new_packets.add(id(back))
                bwd.send(back, now)
        inbox = bwd.deliver(now)
        restart_at = None
        if not restarted and any(id(p) in new_packets for p in inbox):
            inbox = [p for p in inbox if id(p) not in new_packets] + [p for p in inbox if id(p) in new_packets]
            restart_at = next(i for i, p in enumerate(inbox) if id(p) in new_packets)
            restarted = True
        if m == SLAVE_LOST:
            master.slave_lost()
        if m in MASTER_SKIPS:
            m_rows.append(master.skip(m))
        elif m in SAFE or not alive:
            m_rows.append(master.safe(m, inbox, restart_at=restart_at))
        else:
            pkt, rec = master.step(m, inbox, restart_at=restart_at)
            m_rows.append(rec)
            sent.append(tuple(pkt))
            fwd.send(pkt, now)
        arrived = fwd.deliver(now)
        if alive:
            s_rows.append(slave.actuate(m, [] if m in SLAVE_SKIPS else arrived, safe=m in SAFE))
    return {"master": _hashes(m_rows), "slave": _hashes(s_rows), "packets": _hashes(sent, "packet")}


def _hashes(rows: list[tuple], prefix: str | None = None) -> dict[str, str]:
    fields = rows[0]._fields if prefix is None else [f"{prefix}[{i}]" for i in range(len(rows[0]))]
    table = np.array([tuple(float(x) for x in r) for r in rows], dtype=np.float64)
    return {f: hashlib.sha256(np.ascontiguousarray(table[:, i]).tobytes()).hexdigest()[:16]
            for i, f in enumerate(fields)}


def main() -> dict[str, dict[str, dict[str, str]]]:
    return {c: run(c) for c in CONTROLLERS}


if __name__ == "__main__":
    print(json.dumps(main(), indent=1, sort_keys=True))
