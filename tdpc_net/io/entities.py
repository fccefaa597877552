"""The entity layout of a run's Rerun recording: which record field goes where, and in which colour.

docs/design.md §2.4 lists what a recording holds; ``docs/recording.md`` is the layout
for users.  Every per-tick record field of :class:`tdpc_net.master.MasterTick`
and :class:`tdpc_net.slave.SlaveTick` goes into exactly one entity (a group of
related series: a multi-column ``Scalars`` with the field names, units
included, as ``SeriesLines`` names), so that a recording can be read back into
the same columns the run produced (:func:`tdpc_net.io.readback.read`) and the
metrics recomputed from it.  Timelines:

* ``tick`` — the process's own tick index (master n, slave m);
* ``slot`` — the packet index (master n, slave n = m − D), to compare the two
  sides packet by packet (Fig. 6 f);
* ``time`` — scenario time tick·ΔT;
* ``wall`` — real-time runs only: the tick's deadline on the realtime clock.

Writing is :mod:`tdpc_net.io.rerun_writer`, reading back :mod:`tdpc_net.io.readback`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..columns import RelayMessage
from ..master import MASTER_FIELDS
from ..slave import SLAVE_FIELDS

APPLICATION_ID = "tdpc-net"


@dataclass(frozen=True)
class Group:
    """One entity: a set of record fields logged together as one multi-series ``Scalars``."""

    path: str
    fields: tuple[str, ...]


MASTER_GROUPS = (
    Group("/master/velocity", ("v_cmd_mps", "v_m_mps", "v_sd_mps")),
    Group("/master/state", ("x_m_m", "t_s")),
    Group("/master/force/device", ("f_h_N", "f_md_N", "f_m_N")),
    Group("/master/force/predicted", ("f_hat_N", "f_hat_raw_N")),
    Group("/master/energy/continuous", ("E_m_cont_J",)),
    Group("/master/energy/observer", ("W_J", "W_plus_J", "W_true_J")),
    Group("/master/energy/port", ("E_m_J", "P_m_W", "P_s_W")),
    Group("/master/pc/f_pc", ("f_pc_N",)),
    Group("/master/pc/v_pc", ("v_pc_mps",)),
    Group("/master/pc/alpha", ("alpha_m", "alpha_s_req", "alpha_s")),
    Group("/master/pc/case", ("case", "clipped", "guarded", "skipped")),
    Group("/master/network/safe", ("safe",)),
    Group("/master/energy/table1", ("W_table_J",)),
    Group("/master/estimator/theta", ("th_b1", "th_b2", "th_b3", "th_g1", "th_g2", "th_g3")),
    Group("/master/network/horizon", ("horizon",)),
    Group("/master/network/confirmed", ("W_true_n",)),
    Group("/master/tdpn/energy", ("E_in_m_J", "E_out_m_J", "E_diss_m_J", "E_in_s_rx_J")),
    Group("/master/wave", ("u_sqrtW", "v_sqrtW")),
)
SLAVE_GROUPS = (
    Group("/slave/velocity", ("v_sd_mps", "v_s_mps")),
    Group("/slave/command", ("v_m_mps", "v_pc_mps")),
    Group("/slave/force", ("f_s_N",)),
    Group("/slave/state", ("x_s_m",)),
    Group("/slave/energy/continuous", ("E_s_cont_J",)),
    Group("/slave/energy/port", ("E_s_J",)),
    Group("/slave/playout/slot", ("n", "applied_n")),
    Group("/slave/playout/late", ("missed",)),
    Group("/slave/network/safe", ("safe",)),
    Group("/slave/tdpn/energy", ("E_in_s_J", "E_out_s_J", "E_diss_s_J", "E_in_m_rx_J", "W_slave_J")),
    Group("/slave/tdpn/v_pc", ("v_pc_slave_mps",)),
    Group("/slave/tdpn/alpha", ("alpha_slave",)),
    Group("/slave/wave", ("u_sqrtW", "v_sqrtW")),
    Group("/slave/environment/force", ("f_s_true_N",)),
    Group("/slave/environment/contact", ("contact",)),
    Group("/slave/environment/stiffness", ("K_env_Npm",)),
    Group("/slave/sensor/position", ("x_s_meas_m",)),
    Group("/slave/sensor/velocity", ("v_s_meas_mps",)),
)
#: slave entities a recording made before they existed lacks: what they held then, from the others
#: (a perfect sensor, permanent contact; the stiffness unknown)
FILLED = {
    "/slave/environment/force": lambda c: {"f_s_true_N": c["f_s_N"]},
    "/slave/environment/contact": lambda c: {"contact": np.ones_like(c["f_s_N"])},
    "/slave/environment/stiffness": lambda c: {"K_env_Npm": np.full_like(c["f_s_N"], np.nan)},
    "/slave/sensor/position": lambda c: {"x_s_meas_m": c["x_s_m"]},
    "/slave/sensor/velocity": lambda c: {"v_s_meas_mps": c["v_s_mps"]},
}
#: faults, restarts, safe-state entries and verdict failures, as ``TextLog`` on the timelines
EVENTS = "/run/events"
#: real-time runs: how far behind the run the launcher's stream was at each of its polls [s]
LIVE_LAG = "/run/live/lag"
#: a robot process's states as the slave took them (real-time runs with ``slave.robot = "external"``)
ROBOT_STATE = "/robot/state"
#: the run's properties (``Recorder.properties``): what it is, and how it ended
RUN_PROPERTIES = "run"
#: θ_true and ‖θ − θ_true‖/‖θ_true‖ per master tick, where the environment is linear
#: (:class:`tdpc_net.analysis.run_summary.RunSummary`)
THETA_TRUE_FIELDS = ("b1_true", "b2_true", "b3_true", "g1_true", "g2_true", "g3_true")
#: the tick index of each side is the ``tick`` timeline, not a series
TICK_FIELD = {"master": "n", "slave": "m"}
GROUPS = {"master": MASTER_GROUPS, "slave": SLAVE_GROUPS}
FIELDS = {"master": MASTER_FIELDS, "slave": SLAVE_FIELDS}

#: per executed tick of a real-time process: ``/timing/<role>``
TIMING_FIELDS = ("period_error_s", "step_s", "record_s", "missed_total")
#: per message the relay delivered, on ``time`` = stamp − t0 and ``wall`` = delivery:
#: ``/relay/<dir>/delay`` and ``/relay/<dir>/message``
RELAY_DELAY_FIELDS = ("profile_delay_s", "applied_delay_s")
RELAY_MESSAGE_FIELDS = RelayMessage._fields
#: a master's or slave's cumulative message counters, one row per block: ``/<role>/network/counts``
#: (``src``: its sender identity, 32 bits, exact in a float64)
COUNT_FIELDS = ("incarnation", "src", "sent", "received", "duplicates", "invalid")
#: cumulative counters of the relay, one row per block: ``/relay/<dir>/counts``
RELAY_COUNT_FIELDS = ("received", "invalid", "dropped", "duplicated", "reordered", "corrupted", "delivered")


def _check_partition() -> None:
    for role, groups in GROUPS.items():
        logged = [f for g in groups for f in g.fields] + [TICK_FIELD[role]]
        if sorted(logged) != sorted(FIELDS[role]):
            raise RuntimeError(f"recording layout of {role} does not cover its record fields once each")


_check_partition()


#: series colours: the master side in blues and greens, the slave side in oranges and reds,
#: what needs both sides in purples — so that a panel of Fig. 6 tells the sides apart
_PALETTES = {
    "master": [(31, 119, 180), (44, 160, 44), (23, 190, 207), (100, 180, 255), (0, 100, 60), (120, 200, 120)],
    "slave": [(255, 127, 14), (214, 39, 40), (255, 200, 80), (180, 80, 40)],
    "relay": [(188, 189, 34), (227, 119, 194), (255, 255, 120), (200, 160, 255), (150, 150, 150),
              (214, 39, 40), (44, 160, 44)],
    "run": [(148, 103, 189), (227, 119, 194)],
    "timing": [(31, 119, 180), (255, 127, 14), (148, 103, 189), (214, 39, 40)],
    # what the environment really does, against what the slave's sensors say of it (the slave's colours)
    "slave/environment": [(140, 86, 75), (0, 0, 0)],
    "slave/sensor": [(255, 200, 80)],
}


def series_colors(path: str, n: int) -> list[tuple[int, int, int]]:
    """Colours of the ``n`` series of the entity at ``path``."""
    parts = path.strip("/").split("/")
    palette = _PALETTES.get("/".join(parts[:2])) or _PALETTES.get(parts[0], _PALETTES["run"])
    return [palette[i % len(palette)] for i in range(n)]
