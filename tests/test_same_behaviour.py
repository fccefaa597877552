"""Refactors keep the behaviour bit for bit, against figures recorded before them.

``tests/data/simulate-44372c6.json`` holds ``tdpc-net simulate --json`` of commit
44372c6 (before the controller interface and the runtime split) for every
controller × no profile and the profiles paper, jitter, lossy, time-varying and
intercontinental, at ΔT = 10 ms over 20 s (``wall_s`` and ``real_time_factor``
left out).  Every metric must come out the same: integers, booleans and strings
exactly, floating values to 1e-12 relative.  In that file a NaN was written as
the string ``"nan"`` (the JSON of the time).

``tests/data/ticks-44372c6.json`` holds ``tests/tick_script.py`` run on the same
commit: every per-tick field and forward packet through skip, safe, restart and
missed-tick paths, as hashes of their float64 bytes — bit for bit.
"""

import json
import math
from pathlib import Path

import pytest

from tdpc_net.runtime.offline import run_timed, with_profile
from tdpc_net.scenario import Scenario

RECORDED = json.loads((Path(__file__).parent / "data" / "simulate-44372c6.json").read_text(encoding="utf-8"))
REL = 1e-12
#: metrics added after the recording, on purpose (docs/metrics.md): compared by nothing here
ADDED_SINCE = {"chatter_mps", "E_in_m_J", "passive_bound_J"}
#: metrics whose rule changed after the recording, on purpose: checked against the new rule
#: (``passive``: min W_true ≥ −max(1 mJ, 1 % of E_in_m) instead of ≥ −0.02 J, docs/metrics.md)
CHANGED_SINCE = {"passive"}


def differences(old, new, where="") -> list[str]:
    if isinstance(old, dict):
        if not isinstance(new, dict) or set(old) != set(new):
            return [f"{where}: keys {sorted(set(old) ^ set(new or {}))} differ"]
        return [d for k in old for d in differences(old[k], new[k], f"{where}.{k}")]
    if isinstance(old, list):
        if not isinstance(new, (list, tuple)) or len(old) != len(new):
            return [f"{where}: {old!r} != {new!r}"]
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{where}[{i}]")]
    if old in ("nan", "inf", "-inf"):
        old = float(old)
    if isinstance(old, bool) or isinstance(new, bool) or isinstance(old, (str, type(None))):
        return [] if old == new and type(old) is type(new) else [f"{where}: {old!r} != {new!r}"]
    if isinstance(old, int):
        return [] if type(new) is int and old == new else [f"{where}: {old!r} != {new!r}"]
    a, b = float(old), float(new)
    if a == b or (math.isnan(a) and math.isnan(b)):
        return []
    if abs(a - b) <= REL * max(abs(a), abs(b)):
        return []
    return [f"{where}: {a!r} != {b!r} (relative {abs(a - b) / max(abs(a), abs(b)):.1e})"]


@pytest.mark.parametrize("cell", sorted(RECORDED))
def test_every_metric_is_the_one_recorded_before(cell):
    controller, profile = cell.split("/")
    sc = Scenario().with_overrides({"controller.name": controller, "timing.dt_s": 0.01,
                                    "timing.duration_s": 20.0})
    sc, prof = with_profile(sc, None if profile == "constant" else profile)
    m = run_timed(sc, prof)
    m.pop("wall_s"), m.pop("real_time_factor")
    assert set(m) - set(RECORDED[cell]) == ADDED_SINCE            # new metrics, on purpose
    assert m["passive"] == (m["min_W_true_J"] >= m["passive_bound_J"])
    assert m["passive_bound_J"] == -max(1e-3, 0.01 * m["E_in_m_J"])
    for key in ADDED_SINCE | CHANGED_SINCE:
        m.pop(key)
    old = {k: v for k, v in RECORDED[cell].items() if k not in CHANGED_SINCE}
    assert not differences(old, m), differences(old, m)


def test_the_comparison_sees_a_difference():
    assert differences({"x": 1.0, "n": 3, "s": "a"}, {"x": 1.0 + 1e-9, "n": 3, "s": "a"})
    assert differences({"n": 3}, {"n": 4}) and differences({"b": True}, {"b": 1}) and differences({"n": 3}, {"n": 3.0})
    assert not differences({"x": "nan", "y": 1.0}, {"x": math.nan, "y": 1.0 + 1e-15})
    assert len(RECORDED) == 36


TICKS = json.loads((Path(__file__).parent / "data" / "ticks-44372c6.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("controller", sorted(TICKS))
def test_every_recorded_field_of_every_tick_path_is_bit_identical(controller):
    """skip, safe, a slave lost and restarted, missed slave ticks: tests/tick_script.py, as SHA-256
    of every per-tick column and every forward packet (signed zeros count)."""
    import tick_script
    new = tick_script.run(controller)
    changed = {side: sorted(f for f, h in TICKS[controller][side].items() if new[side].get(f) != h)
               for side in TICKS[controller]}
    assert changed == {"master": [], "slave": [], "packets": []}
    assert set(new["master"]) == set(TICKS[controller]["master"])
