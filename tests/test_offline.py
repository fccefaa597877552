"""tdpc_net/runtime/offline.py: offline runs, one or many side by side."""

from __future__ import annotations

import pytest

from tdpc_net.runtime.offline import run_timed_many
from tdpc_net.runtime.runfiles import dumps
from tdpc_net.scenario import Scenario

OWN = ("wall_s", "real_time_factor")       # each process's own timing


def test_runs_side_by_side_give_the_results_of_one_after_another_in_order():
    runs = [(Scenario().with_overrides({"timing.duration_s": 2.0, "controller.name": c}), None)
            for c in ("ptdpc-anchored", "none", "tdpn")]
    taken: list[int] = []
    apart = run_timed_many(runs, jobs=2, finished=taken.append)
    alone = run_timed_many(runs, jobs=1)
    assert taken == [0, 1, 2]
    assert [m["controller"] for m in apart] == ["ptdpc-anchored", "none", "tdpn"]
    # as JSON: a metric that is NaN (no contact in the run, say) is the same NaN in both
    assert [dumps({k: v for k, v in m.items() if k not in OWN}) for m in apart] == \
        [dumps({k: v for k, v in m.items() if k not in OWN}) for m in alone]


def test_no_process_to_run_on_is_an_error():
    with pytest.raises(ValueError, match="jobs = 0"):
        run_timed_many([(Scenario(), None)], jobs=0)
