"""Refactors keep the behaviour bit for bit, against figures recorded before them.

``tests/data/simulate-120c498.json`` holds ``tdpc-net simulate --json`` of commit
120c498 for every controller × no profile and the profiles paper, jitter, lossy,
time-varying and intercontinental, at ΔT = 10 ms over 20 s (``wall_s`` and
``real_time_factor`` left out).  Every metric must come out the same: integers,
booleans and strings exactly, floating values to 1e-12 relative.  A NaN is written
as the string ``"nan"``.

``tests/data/ticks-120c498.json`` holds ``tests/tick_script.py`` run on the same
commit: every per-tick field and forward packet through skip, safe, restart and
missed-tick paths, as hashes of their float64 bytes — bit for bit.

Recorded again at 120c498, where the continuous energy entered the verdict and
``ptdpc-anchored`` and ``tdpn`` came to count their ports exactly (docs/design.md
§3.14).  Against the recording of 7b8bf4b before it (348e23a for ptdpc-anchored),
every metric of ``none``, ``tdpa``, ``ptdpc``, ``ptdpc-deriv`` and ``wave`` came out
the same; the new keys (``min_E_cont_J``, ``min_E_cont_t_s``, ``passive_W_true``,
``passive_E_cont``, ``energies_disagree``) and those added since 7b8bf4b (contact,
identification) are now recorded too.  Their ticks changed only where a restart
is budgeted (a forward packet's ``E_in_J``, the slave's ``E_in_m_rx_J`` and
``W_slave_J``): the slaves' output is the one they report (``E_out_J``) rather than
``E_s + E_in``, equal to the last bits.  ``ptdpc-anchored`` and ``tdpn`` changed on
purpose; the note of that change lists their figures before → after.
"""

import json
import math
from pathlib import Path

import pytest

from tdpc_net.runtime.offline import run_timed, with_profile
from tdpc_net.scenario import Scenario

RECORDED = json.loads((Path(__file__).parent / "data" / "simulate-120c498.json").read_text(encoding="utf-8"))
REL = 1e-12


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
    assert not differences(RECORDED[cell], m), differences(RECORDED[cell], m)


def test_the_comparison_sees_a_difference():
    assert differences({"x": 1.0, "n": 3, "s": "a"}, {"x": 1.0 + 1e-9, "n": 3, "s": "a"})
    assert differences({"n": 3}, {"n": 4}) and differences({"b": True}, {"b": 1}) and differences({"n": 3}, {"n": 3.0})
    assert not differences({"x": "nan", "y": 1.0}, {"x": math.nan, "y": 1.0 + 1e-15})
    assert len(RECORDED) == 42


TICKS = json.loads((Path(__file__).parent / "data" / "ticks-120c498.json").read_text(encoding="utf-8"))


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
