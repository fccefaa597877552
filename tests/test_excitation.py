"""The operator's command (tdpc_net.excitation) against its definitions and closed forms."""

from __future__ import annotations

import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from tdpc_net.excitation import (NAMES, Chirp, Excitation, ExcitationError, HeldLiveCommand, Live, Multisine, Sine,
                                 Trajectory, from_operator)

EXAMPLE = Path(__file__).resolve().parents[1] / "tdpc_net" / "scenarios" / "trajectory-example.csv"

VEL_T = (0.0, 0.5, 1.0, 1.7, 2.5, 3.0)
VEL_V = (0.0, 0.1, 0.12, -0.05, -0.08, 0.03)          # last sample ≠ 0: a step to rest after 3 s
POS_T = (0.2, 0.6, 1.0, 1.5, 2.3, 3.0)                 # starts after 0, x0 ≠ 0
POS_X = (0.01, 0.02, 0.045, 0.03, 0.015, 0.02)


def _write_csv(path: Path, header: str, t: tuple[float, ...], y: tuple[float, ...]) -> Path:
    path.write_text(header + "\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t, y)), encoding="utf-8")
    return path


def _build(kind: str, tmp_path: Path) -> Excitation:
    if kind == "sine":
        return Sine(0.08, 0.7)
    if kind == "multisine":
        return Multisine((0.3, 1.1, 2.9), (0.05, 0.02, 0.01))
    if kind == "chirp-up":
        return Chirp(0.1, 0.5, 4.0, 6.0)
    if kind == "chirp-down":
        return Chirp(0.1, 4.0, 0.5, 6.0)
    if kind == "chirp-flat":
        return Chirp(0.1, 1.3, 1.3, 6.0)
    if kind == "chirp-slow":            # k = 1e-9 Hz/s: the closed form must not cancel
        return Chirp(0.1, 2.0, 2.0 + 6e-9, 6.0)
    if kind == "trajectory-v":
        return Trajectory.from_csv(_write_csv(tmp_path / "v.csv", "t_s,v_mps", VEL_T, VEL_V))
    if kind == "trajectory-x":
        return Trajectory.from_csv(_write_csv(tmp_path / "x.csv", "t_s,x_m", POS_T, POS_X))
    if kind == "example":
        return Trajectory.from_csv(EXAMPLE)
    raise AssertionError(kind)


KINDS = ("sine", "multisine", "chirp-up", "chirp-down", "chirp-flat", "chirp-slow",
         "trajectory-v", "trajectory-x", "example")


@pytest.fixture(params=KINDS)
def excitation(request: pytest.FixtureRequest, tmp_path: Path) -> Excitation:
    return _build(request.param, tmp_path)


def _end_s(e: Excitation) -> float:
    """Where the command changes regime: the end of the sweep or of the samples."""
    if isinstance(e, Chirp):
        return e.sweep_s
    if isinstance(e, Trajectory):
        return e.end_s
    return 4.0


def _breaks(e: Excitation) -> list[float]:
    return list(e.t_s) if isinstance(e, Trajectory) else [_end_s(e)]


def _integrals(e: Excitation, times: list[float]) -> list[float]:
    """∫_0^t v_cmd for each t, by Gauss–Kronrod between the kinks and on a 0.05 s grid."""
    t_max = max(times)
    pts = sorted({0.0, *times, *(b for b in _breaks(e) if 0.0 < b < t_max),
                  *np.arange(0.0, t_max, 0.05).tolist()})
    acc, cum = 0.0, {0.0: 0.0}
    for a, b in zip(pts, pts[1:]):
        acc += quad(e.v_cmd_mps, a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0]
        cum[b] = acc
    return [cum[t] for t in times]


def _grid(e: Excitation, step_s: float = 1e-4) -> np.ndarray:
    return np.arange(-0.5, _end_s(e) + 3.0, step_s)


# ----------------------------------------------------------------------------- closed forms


def test_sine_samples_equal_the_formula():
    a, f = 0.08, 0.7
    e, w = Sine(a, f), 2.0 * math.pi * f
    assert e.v_cmd_mps(0.0) == 0.0 and e.x_cmd_m(0.0) == 0.0
    for t in np.linspace(0.0, 30.0, 1237)[1:]:
        assert e.v_cmd_mps(t) == pytest.approx(a * math.sin(w * t), abs=1e-15 * a)
        assert e.x_cmd_m(t) == pytest.approx(a / w * (1.0 - math.cos(w * t)), abs=2e-15 * a / w)
    assert e.name == "sine" and e.peak_mps == a and e.highest_hz == f


def test_sine_peak_x_is_bit_identical_to_the_formula():
    for a, f in ((0.08, 0.7), (0.1, 1.0), (0.037, 3.3), (1.0, 0.013)):
        assert Sine(a, f).peak_x_m == a / (2.0 * math.pi * f)


def test_multisine_samples_equal_the_formula():
    f, a = (0.3, 1.1, 2.9), (0.05, 0.02, 0.01)
    e = Multisine(f, a)
    assert e.v_cmd_mps(0.0) == 0.0 and e.x_cmd_m(0.0) == 0.0
    for t in np.linspace(0.0, 30.0, 1237)[1:]:
        v = sum(ai * math.sin(2 * math.pi * fi * t) for fi, ai in zip(f, a))
        x = sum(ai / (2 * math.pi * fi) * (1.0 - math.cos(2 * math.pi * fi * t)) for fi, ai in zip(f, a))
        assert e.v_cmd_mps(t) == pytest.approx(v, abs=1e-15 * sum(a))
        assert e.x_cmd_m(t) == pytest.approx(x, abs=4e-15 * e.peak_x_m)
    assert e.peak_mps == pytest.approx(0.08, rel=1e-15)
    assert e.peak_x_m == pytest.approx(sum(ai / (2 * math.pi * fi) for fi, ai in zip(f, a)), rel=1e-15)
    assert e.highest_hz == 2.9


def test_single_component_multisine_is_the_sine():
    m, s = Multisine((0.7,), (0.08,)), Sine(0.08, 0.7)
    for t in np.linspace(0.0, 10.0, 101):
        assert m.v_cmd_mps(t) == s.v_cmd_mps(t) and m.x_cmd_m(t) == s.x_cmd_m(t)
    assert m.peak_x_m == s.peak_x_m


# ----------------------------------------------------------------------------- every excitation


def test_x_is_the_integral_of_v(excitation: Excitation):
    end = _end_s(excitation)
    times = [0.0123, 0.377, 0.61 * end, end, end + 0.7771, end + 2.5]
    for t, ref in zip(times, _integrals(excitation, times)):
        assert excitation.x_cmd_m(t) == pytest.approx(ref, abs=1e-9), f"t = {t}"


def test_v_is_the_derivative_of_x(excitation: Excitation):
    end, h = _end_s(excitation), 1e-6
    for t in (0.0137, 0.4321, 0.523 * end + 0.0011, 0.871 * end + 0.0017, end + 0.4133):
        central = (excitation.x_cmd_m(t + h) - excitation.x_cmd_m(t - h)) / (2.0 * h)
        assert excitation.v_cmd_mps(t) == pytest.approx(central, abs=1e-8), f"t = {t}"


def test_at_rest_before_zero(excitation: Excitation):
    for t in (-5.0, -1e-3, -1e-12):
        assert excitation.v_cmd_mps(t) == 0.0 and excitation.x_cmd_m(t) == 0.0
    assert excitation.x_cmd_m(0.0) == 0.0


def test_peak_bounds_v_and_peak_x_is_the_excursion(excitation: Excitation):
    g = _grid(excitation)
    v = np.abs([excitation.v_cmd_mps(t) for t in g])
    assert v.max() <= excitation.peak_mps * (1.0 + 1e-12)
    if isinstance(excitation, (Sine, Chirp, Trajectory)):    # reached (a multisine's sum is a bound only)
        assert v.max() >= 0.99 * excitation.peak_mps
    if isinstance(excitation, Trajectory):
        x = np.array([excitation.x_cmd_m(t) for t in g[::4]])
        assert 0.5 * (x.max() - x.min()) == pytest.approx(excitation.peak_x_m, rel=1e-2)
    assert excitation.highest_hz > 0.0


def test_names_are_the_registry():
    assert NAMES == ("sine", "multisine", "chirp", "trajectory", "live")
    assert (Sine.name, Multisine.name, Chirp.name, Trajectory.name, Live.name) == NAMES


# ----------------------------------------------------------------------------- live


def test_a_live_command_declares_its_bounds_and_is_held_between_samples():
    live = Live(0.24, 2.0)
    assert (live.peak_mps, live.highest_hz) == (0.24, 2.0)
    assert live.peak_x_m == pytest.approx(0.24 / (4 * math.pi))
    assert live.v_cmd_mps(3.0) == live.x_cmd_m(3.0) == 0.0          # nobody there: rest
    held = HeldLiveCommand(live)
    held.hold(0.012, -0.05)
    assert (held.x_cmd_m(1.0), held.x_cmd_m(1.01), held.v_cmd_mps(7.0)) == (0.012, 0.012, -0.05)
    assert (held.peak_mps, held.peak_x_m) == (live.peak_mps, live.peak_x_m)
    with pytest.raises(ExcitationError, match=r"operator.frequency_hz = 0.0: must be finite and > 0"):
        Live(0.24, 0.0)


def test_a_held_live_command_integrates_exactly_as_a_constant_one():
    """Over a tick the plant sees the held sample at both ends: the exact map of a constant command."""
    from tdpc_net.master_plant import HeldCommandMasterPlant
    from tdpc_net.scenario import Scenario
    sc = Scenario()
    held = HeldLiveCommand(Live(0.24, 2.0))
    plant = HeldCommandMasterPlant(sc.operator, sc.master, 0.01, held)
    held.hold(0.01, 0.0)
    for n in range(400):                             # a step of the command: the hand pulls the device there
        plant.sample(n * 0.01)
        plant.advance(0.0)
    assert plant.x_m == pytest.approx(0.01, abs=1e-4) and abs(plant.v_m) < 1e-3
    assert plant.E_m_cont_J == 0.0                   # no force displayed: no port energy


# ----------------------------------------------------------------------------- chirp


def _zero_crossings(e: Excitation, t_end: float) -> list[float]:
    g = np.arange(1e-6, t_end, 1e-3)
    v = np.array([e.v_cmd_mps(t) for t in g])
    idx = np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]
    return [brentq(e.v_cmd_mps, g[i], g[i + 1], xtol=1e-14, rtol=1e-15) for i in idx]


@pytest.mark.parametrize("f0, f1", [(0.5, 4.0), (4.0, 0.5)], ids=["up", "down"])
def test_chirp_crossings_follow_the_instantaneous_frequency(f0: float, f1: float):
    T = 6.0
    e, k = Chirp(0.1, f0, f1, T), (f1 - f0) / T
    crossings = _zero_crossings(e, T + 2.1)
    n_sweep = T * (f0 + f1)              # φ(T)/π = T (f0 + f1) half-cycles during the sweep
    expected = []
    for n in range(1, len(crossings) + 1):
        if n <= n_sweep:                 # f0 t + k t²/2 = n/2
            expected.append(n / (f0 + math.sqrt(f0 * f0 + k * n)))
        else:                            # then f1: φ(T) + 2π f1 (t − T) = nπ
            expected.append(T + (n - n_sweep) / (2.0 * f1))
    assert len(crossings) == math.floor(n_sweep + 2.0 * 2.1 * f1)
    np.testing.assert_allclose(crossings, expected, rtol=0, atol=1e-9)
    # half-period between crossings ↔ f(t) = f0 + (f1 − f0) t/T at the midpoint
    c = np.array(crossings)
    mid, f_est = 0.5 * (c[1:] + c[:-1]), 0.5 / np.diff(c)
    f_def = np.where(mid < T, f0 + k * mid, f1)
    np.testing.assert_allclose(f_est[np.abs(mid - T) > 0.5], f_def[np.abs(mid - T) > 0.5], rtol=1e-2)
    assert [e.frequency_hz(t) for t in (0.0, 0.5 * T, T, T + 1.0)] == \
        pytest.approx([f0, 0.5 * (f0 + f1), f1, f1], rel=1e-15)


def test_chirp_with_equal_frequencies_is_the_sine():
    c, s = Chirp(0.1, 1.3, 1.3, 6.0), Sine(0.1, 1.3)
    for t in np.linspace(0.0, 15.0, 1501):
        assert c.v_cmd_mps(t) == pytest.approx(s.v_cmd_mps(t), abs=1e-12)
        assert c.x_cmd_m(t) == pytest.approx(s.x_cmd_m(t), abs=1e-12)
    assert c.peak_x_m == pytest.approx(s.peak_x_m, rel=1e-15)


def test_chirp_is_continuous_at_the_end_of_the_sweep():
    e = Chirp(0.1, 0.5, 4.0, 6.0)
    for f in (e.v_cmd_mps, e.x_cmd_m):
        assert f(6.0 - 1e-9) == pytest.approx(f(6.0 + 1e-9), abs=1e-8)
    assert e.peak_mps == 0.1 and e.highest_hz == 4.0
    assert e.peak_x_m == 0.1 / (2.0 * math.pi * 0.5)
    assert Chirp(0.1, 4.0, 0.5, 6.0).peak_x_m == 0.1 / (2.0 * math.pi * 0.5)


# ----------------------------------------------------------------------------- trajectory


def test_velocity_trajectory_at_the_knots(tmp_path: Path):
    e = _build("trajectory-v", tmp_path)
    assert e.column == "v_mps" and e.t_s == VEL_T and e.values == VEL_V
    X = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(VEL_T) * (np.array(VEL_V[:-1]) + VEL_V[1:]))])
    for t, v, x in zip(VEL_T, VEL_V, X):
        assert e.v_cmd_mps(t) == v
        assert e.x_cmd_m(t) == pytest.approx(x, abs=1e-15)
    # linear between the knots
    assert e.v_cmd_mps(1.35) == pytest.approx(0.5 * (0.12 - 0.05), abs=1e-15)
    # at rest after the end: v = 0, x holds
    for t in (3.0 + 1e-9, 3.5, 100.0):
        assert e.v_cmd_mps(t) == 0.0 and e.x_cmd_m(t) == pytest.approx(X[-1], abs=1e-15)
    assert e.peak_mps == 0.12 and e.highest_hz == pytest.approx(1.0, rel=1e-12)


def test_position_trajectory_at_the_knots(tmp_path: Path):
    e = _build("trajectory-x", tmp_path)
    assert e.column == "x_m" and e.start_s == 0.2 and e.end_s == 3.0
    for t, x in zip(POS_T, POS_X):
        assert e.x_cmd_m(t) == pytest.approx(x - POS_X[0], abs=1e-15)
    # clamped: starts and ends at rest, so v is continuous with the rest before and after
    assert e.v_cmd_mps(0.2) == 0.0 and e.v_cmd_mps(3.0) == 0.0
    assert abs(e.v_cmd_mps(3.0 - 1e-7)) < 1e-6 and abs(e.v_cmd_mps(0.2 + 1e-7)) < 1e-6
    for t in (0.0, 0.1, 0.2 - 1e-12):
        assert e.v_cmd_mps(t) == 0.0 and e.x_cmd_m(t) == 0.0
    for t in (3.0 + 1e-9, 4.0, 100.0):
        assert e.v_cmd_mps(t) == 0.0 and e.x_cmd_m(t) == pytest.approx(POS_X[-1] - POS_X[0], abs=1e-15)


def test_the_shipped_example():
    assert EXAMPLE.read_text(encoding="utf-8").splitlines()[0] == "t_s,x_m"
    e = from_operator(SimpleNamespace(excitation="trajectory", trajectory_csv=str(EXAMPLE)))
    assert isinstance(e, Trajectory) and e.column == "x_m"
    assert 15.0 <= e.end_s <= 25.0 and len(e.t_s) < 500
    assert e.peak_mps <= 0.25
    g = np.arange(0.0, e.end_s, 1e-3)
    v = np.abs([e.v_cmd_mps(t) for t in g])
    assert v.max() == pytest.approx(e.peak_mps, rel=1e-2)
    assert 0.02 <= 2.0 * e.peak_x_m <= 0.06          # a few centimetres of reach
    assert max(e.x_cmd_m(t) for t in g) == pytest.approx(0.05, abs=1e-3)


def test_trajectory_accepts_padding_blank_lines_and_a_bom(tmp_path: Path):
    p = tmp_path / "padded.csv"
    p.write_bytes("\ufeff t_s , v_mps \n\n0, 0\n 1 ,0.1\n\n2,0\n".encode("utf-8"))
    e = Trajectory.from_csv(p)
    assert e.t_s == (0.0, 1.0, 2.0) and e.values == (0.0, 0.1, 0.0)
    assert e.x_cmd_m(2.0) == pytest.approx(0.1, abs=1e-15)


# ----------------------------------------------------------------------------- errors


@pytest.mark.parametrize("content, message", [
    (b"", r": empty trajectory file.*'t_s,x_m'.*'t_s,v_mps'"),
    (b"\xff\xfet_s,x_m\n0,0\n1,1\n", r": trajectory file is not UTF-8 text \(invalid start byte at byte 0\)"),
    (b"0,0\n1,0.1\n", r":1: no header row.*'0,0'.*'t_s,x_m' \(position\) or 't_s,v_mps' \(velocity\)"),
    (b"t_s,pos\n0,0\n1,0.1\n", r":1: unknown header 't_s,pos' \(column 2 'pos'\); accepted headers: 't_s,x_m'"),
    (b"time,x_m\n0,0\n1,0.1\n", r":1: unknown header 'time,x_m' \(column 1 'time', expected 't_s'\)"),
    (b"t_s,x_m,v_mps\n0,0,0\n", r":1: unknown header 't_s,x_m,v_mps' \(3 columns\)"),
    (b"t_s,x_m\n0,0\n1,abc\n", r":3: column x_m: 'abc' is not a number"),
    (b"t_s,v_mps\n0,0\nx1,0.1\n", r":3: column t_s: 'x1' is not a number"),
    (b"t_s,x_m\n0,0\n1,\n", r":3: column x_m: empty cell"),
    (b"t_s,x_m\n0,0\n1,0.1,7\n", r":3: expected 2 cells \(t_s,x_m\), got 3: '1,0.1,7'"),
    (b"t_s,x_m\n0,0\n1,nan\n", r":3: column x_m: nan is not finite"),
    (b"t_s,v_mps\n0,0\ninf,0.1\n", r":3: column t_s: inf is not finite"),
    (b"t_s,x_m\n0,0\n\n0.5,0.1\n0.5,0.2\n", r":5: column t_s: 0.5 is not after 0.5 \(line 4\); "
                                            r"times must strictly increase"),
    (b"t_s,x_m\n0,0\n1,0.1\n0.9,0.2\n", r":4: column t_s: 0.9 is not after 1.0 \(line 3\)"),
    (b"t_s,x_m\n-0.5,0\n1,0.1\n", r":2: column t_s: -0.5 is negative"),
    (b"t_s,x_m\n0,0\n", r": 1 data row; a trajectory needs at least 2"),
    (b"t_s,v_mps\n", r": 0 data rows; a trajectory needs at least 2"),
], ids=["empty", "not-utf8", "no-header", "unknown-column", "unknown-time", "three-columns",
        "not-a-number", "bad-time", "empty-cell", "cell-count", "nan", "inf", "repeated-time",
        "decreasing-time", "negative-time", "one-row", "no-rows"])
def test_bad_trajectory_files(tmp_path: Path, content: bytes, message: str):
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    with pytest.raises(ExcitationError, match=re.escape(str(p)) + message):
        Trajectory.from_csv(p)


def test_missing_trajectory_file(tmp_path: Path):
    p = tmp_path / "absent.csv"
    with pytest.raises(ExcitationError, match=re.escape(str(p)) + r": cannot read trajectory file: No such file"):
        Trajectory.from_csv(p)


@pytest.mark.parametrize("build, message", [
    (lambda: Sine(-0.1, 1.0), r"operator\.amplitude_mps = -0\.1: must be finite and >= 0"),
    (lambda: Sine(0.1, 0.0), r"operator\.frequency_hz = 0\.0: must be finite and > 0"),
    (lambda: Sine(float("nan"), 1.0), r"operator\.amplitude_mps = nan"),
    (lambda: Sine("0.1", 1.0), r"operator\.amplitude_mps = '0\.1': expected a number"),
    (lambda: Sine(True, 1.0), r"operator\.amplitude_mps = True: expected a number"),
    (lambda: Multisine((1.0, 2.0), (0.1,)), r"operator\.frequencies_hz has 2 entries but "
                                            r"operator\.amplitudes_mps has 1"),
    (lambda: Multisine((), ()), r"operator\.frequencies_hz: empty"),
    (lambda: Multisine((1.0, -2.0), (0.1, 0.1)), r"operator\.frequencies_hz\[1\] = -2\.0: must be finite and > 0"),
    (lambda: Multisine((1.0, 2.0), (0.1, -0.1)), r"operator\.amplitudes_mps\[1\] = -0\.1: must be finite and >= 0"),
    (lambda: Multisine(1.0, 0.1), r"operator\.frequencies_hz = 1\.0: expected a sequence"),
    (lambda: Chirp(0.1, 0.0, 1.0, 5.0), r"operator\.f0_hz = 0\.0: must be finite and > 0"),
    (lambda: Chirp(0.1, 1.0, -1.0, 5.0), r"operator\.f1_hz = -1\.0"),
    (lambda: Chirp(0.1, 1.0, 2.0, 0.0), r"operator\.sweep_s = 0\.0: must be finite and > 0"),
    (lambda: Chirp(0.1, 1.0, 2.0, math.inf), r"operator\.sweep_s = inf"),
    (lambda: Chirp(-1.0, 1.0, 2.0, 5.0), r"operator\.amplitude_mps = -1\.0"),
])
def test_bad_parameters(build, message: str):
    with pytest.raises(ExcitationError, match=message):
        build()


# ----------------------------------------------------------------------------- from_operator


def _operator(**kw) -> SimpleNamespace:
    base = dict(excitation="sine", amplitude_mps=0.1, frequency_hz=1.0, frequencies_hz=(0.5, 2.0),
                amplitudes_mps=(0.05, 0.02), f0_hz=0.2, f1_hz=3.0, sweep_s=10.0, trajectory_csv=None)
    return SimpleNamespace(**{**base, **kw})


def test_from_operator_builds_each_type(tmp_path: Path):
    assert from_operator(_operator()) == Sine(0.1, 1.0)
    assert from_operator(_operator(excitation="multisine")) == Multisine((0.5, 2.0), (0.05, 0.02))
    assert from_operator(_operator(excitation="chirp")) == Chirp(0.1, 0.2, 3.0, 10.0)
    csv = _write_csv(tmp_path / "v.csv", "t_s,v_mps", VEL_T, VEL_V)
    e = from_operator(_operator(excitation="trajectory", trajectory_csv=str(csv)))
    assert isinstance(e, Trajectory) and e.values == VEL_V and e.path == str(csv)
    for kind in NAMES:
        assert from_operator(_operator(excitation=kind, trajectory_csv=str(csv))).name == kind


def test_from_operator_errors():
    with pytest.raises(ExcitationError, match=r"operator\.trajectory_csv: not set"):
        from_operator(_operator(excitation="trajectory"))
    with pytest.raises(ExcitationError, match=r"operator\.excitation = 'square': unknown; "
                                              r"choose one of sine, multisine, chirp, trajectory"):
        from_operator(_operator(excitation="square"))
    with pytest.raises(ExcitationError, match=r"operator\.frequency_hz = -1"):
        from_operator(_operator(frequency_hz=-1.0))
    with pytest.raises(ExcitationError, match=r"operator\.f0_hz: missing"):
        from_operator(SimpleNamespace(excitation="chirp", amplitude_mps=0.1))
