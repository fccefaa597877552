import math
import statistics

import numpy as np
import pytest

from tdpc_net import profiles
from tdpc_net.profiles import DirectionProfile, DirectionSampler, GilbertElliott, ProfileError, Step
from tdpc_net.scenario import Scenario
from tdpc_net.simulator import simulate

REQUIRED = {"paper", "paper-swapped", "zero", "jitter", "time-varying", "lossy", "intercontinental", "trace"}
MS = 1_000_000


def draw(prof: DirectionProfile, n=20000, dt_ns=MS, seed=0):
    s = DirectionSampler(prof, seed=seed)
    return s, [s.sample(i * dt_ns) for i in range(n)]


def delays_ms(out):
    return np.array([c[0][0] / MS for c in out if c])


def test_every_required_profile_ships_and_loads():
    assert REQUIRED <= set(profiles.shipped())
    for name in profiles.shipped():
        p = profiles.load(name)
        assert p.name == name and p.description
    assert profiles.load("paper").forward.delay_ms == 200 and profiles.load("paper").backward.delay_ms == 300
    assert profiles.load("paper-swapped").forward.delay_ms == 300


def write(tmp_path, text, name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.mark.parametrize("body, match", [
    ("[forward]\ndelay_ms = 10\nfoo = 1\n[backward]\n", r"\[forward\]: unknown key 'foo'"),
    ("[forward]\ndelay_ms = -5\n[backward]\n", r"\[forward\]: delay_ms = -5: must be >= 0"),
    ("[forward]\nloss_pct = 150\n[backward]\n", r"\[forward\]: loss_pct = 150: must be <= 100"),
    ("[forward]\n[backward]\njitter_ms = 'x'\n", r"\[backward\]: jitter_ms = 'x': expected a number"),
    ("[forward]\ndistribution = 'cauchy'\n[backward]\n", r"distribution = 'cauchy': choose one of"),
    ("[forward]\norder = 'fifo'\nreorder_pct = 5\n[backward]\n", r"reorder_pct = 5 needs order = \"netem\""),
    ("[forward]\n[forward.gemodel]\nr_pct = 5\n[backward]\n", r"\[forward\]\.gemodel: p_pct is required"),
    ("[forward]\nloss_pct = 1\n[forward.gemodel]\np_pct = 1\n[backward]\n", r"loss_pct and gemodel are exclusive"),
    ("[forward]\n", r"missing table \[backward\]"),
    ("seed = 1.5\n[forward]\n[backward]\n", r"seed = 1.5: expected an integer"),
    ("colour = 1\n[forward]\n[backward]\n", r"unknown key 'colour'"),
    ("[forward]\ntrace = 'nope.csv'\n[backward]\n", r"trace = '.*nope\.csv': cannot read trace file"),
    ("[forward]\n[[forward.schedule]]\nat_s = 5\n[backward]\n", r"schedule\[0\]: expected \{at_s, delay_ms"),
    ("[forward]\n[[forward.schedule]]\nat_s = 5\ndelay_ms = 1\n[[forward.schedule]]\nat_s = 2\ndelay_ms = 1\n"
     "[backward]\n", r"schedule\[1\]: at_s = 2 before the previous step's end"),
    ("[forward\n", r"not valid TOML"),
    ("[forward]\ngap = 99999999999999999999\n[backward]\n", r"gap = 99999999999999999999: must be <= 1000000"),
    ("[forward]\ndelay_ms = 1e400\n[backward]\n", r"delay_ms = inf: must be finite"),
])
def test_bad_profile_names_file_key_and_value(tmp_path, body, match):
    f = write(tmp_path, body)
    with pytest.raises(ProfileError, match=match) as exc:
        profiles.load(f)
    assert str(f) in str(exc.value) or "nope.csv" in str(exc.value)


@pytest.mark.parametrize("csv, match", [
    ("time_s,delay_ms\n0,10\n1,abc\n", r"trace\.csv:3: not a number in '1,abc'"),
    ("0,10\n1\n", r"trace\.csv:2: expected 'time_s,delay_ms'"),
    ("0,10\n0,12\n", r"trace\.csv:2: times must increase"),
    ("0,-10\n", r"trace\.csv:1: time and delay must be finite and >= 0"),
    ("time_s,delay_ms\n", r"trace\.csv: trace file has no samples"),
])
def test_malformed_trace_csv(tmp_path, csv, match):
    (tmp_path / "trace.csv").write_text(csv)
    f = write(tmp_path, "[forward]\ntrace = 'trace.csv'\n[backward]\n")
    with pytest.raises(ProfileError, match=match):
        profiles.load(f)


def test_non_utf8_trace_names_the_file(tmp_path):
    (tmp_path / "trace.csv").write_bytes(b"0,1\n\xff\xfe\n")
    f = write(tmp_path, "[forward]\ntrace = 'trace.csv'\n[backward]\n")
    with pytest.raises(ProfileError, match=r"trace = '.*trace\.csv': not UTF-8 text"):
        profiles.load(f)


def test_default_distribution_is_netems_uniform():
    assert DirectionProfile().distribution == "uniform"


def test_unknown_profile_name_lists_the_shipped_ones():
    with pytest.raises(ProfileError, match=r"unknown profile 'papr': not a shipped profile \(.*paper.*\) "
                                           r"and no such file"):
        profiles.load("papr")


def test_a_shipped_name_wins_over_a_folder_or_file_of_that_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()
    (tmp_path / "jitter").write_text("not a profile", encoding="utf-8")
    assert profiles.load("paper").forward.delay_ms == 200.0
    assert profiles.load("jitter").forward.jitter_ms == 10.0
    with pytest.raises(ProfileError, match=r"unknown profile 'paper/': .* is a folder"):
        profiles.load("paper/")


def test_shipped_profiles_are_package_data():
    """Read through importlib.resources from the installed package, trace file beside them."""
    from importlib import resources
    folder = resources.files(profiles.SHIPPED_PACKAGE)
    assert {f"{n}.toml" for n in profiles.shipped()} <= {r.name for r in folder.iterdir()}
    trace = profiles.load("trace")
    assert trace.forward.trace and trace.forward.trace_file.endswith("trace.csv")


def test_constant_delay_is_exact():
    _, out = draw(DirectionProfile(delay_ms=200), n=100)
    assert all(c == ((200 * MS, 0),) for c in out)


def test_uniform_and_normal_jitter_statistics():
    _, out = draw(DirectionProfile(delay_ms=100, jitter_ms=10, distribution="uniform"))
    d = delays_ms(out)
    assert d.min() >= 90 and d.max() <= 110
    assert d.mean() == pytest.approx(100, abs=0.3) and d.std() == pytest.approx(10 / math.sqrt(3), rel=0.03)
    _, out = draw(DirectionProfile(delay_ms=100, jitter_ms=10, distribution="normal"))
    d = delays_ms(out)
    assert d.mean() == pytest.approx(100, abs=0.3) and d.std() == pytest.approx(10, rel=0.03)
    assert d.min() >= 60 and d.max() <= 140          # netem's tables clip at 4σ


@pytest.mark.parametrize("dist", ["pareto", "paretonormal"])
def test_heavy_tailed_jitter_is_skewed_right_and_clipped(dist):
    _, out = draw(DirectionProfile(delay_ms=100, jitter_ms=10, distribution=dist))
    d = delays_ms(out)
    assert statistics.median(d) < d.mean()           # right-skewed
    assert d.max() <= 140 and d.min() >= 100 - 10 * 2.0
    assert d.mean() == pytest.approx(100, abs=1.5)   # zero-mean deviate


def test_correlation_makes_successive_delays_alike():
    def lag1(corr):
        _, out = draw(DirectionProfile(delay_ms=100, jitter_ms=10, distribution="uniform",
                                       correlation_pct=corr))
        d = delays_ms(out)
        return np.corrcoef(d[:-1], d[1:])[0, 1]
    assert abs(lag1(0)) < 0.03
    assert lag1(75) > 0.5


def test_random_loss_rate():
    s, out = draw(DirectionProfile(delay_ms=1, loss_pct=5))
    assert s.n_dropped / s.n_sampled == pytest.approx(0.05, abs=0.006)
    assert s.n_dropped == sum(1 for c in out if not c)


def test_gilbert_elliott_loss_rate_and_bursts():
    ge = GilbertElliott(p_pct=1.0, r_pct=25.0, loss_bad_pct=100.0, loss_good_pct=0.0)
    s, out = draw(DirectionProfile(delay_ms=1, gemodel=ge), n=100_000)
    lost = np.array([not c for c in out])
    # stationary P(bad) = p/(p+r); in the bad state every packet is lost
    assert lost.mean() == pytest.approx(1.0 / 26.0, rel=0.1)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]]))))[::2]
    assert runs.mean() == pytest.approx(4.0, rel=0.15)   # mean burst 1/r


def test_duplicates_reorder_corrupt():
    s, out = draw(DirectionProfile(delay_ms=10, duplicate_pct=10))
    assert sum(len(c) == 2 for c in out) / len(out) == pytest.approx(0.10, abs=0.01)
    assert s.n_duplicated == sum(len(c) == 2 for c in out)
    s, out = draw(DirectionProfile(delay_ms=10, reorder_pct=20))
    zero = [c[0][0] == 0 for c in out]
    assert sum(zero) / len(zero) == pytest.approx(0.20, abs=0.01) and s.n_reordered == sum(zero)
    s, out = draw(DirectionProfile(delay_ms=10, reorder_pct=100, gap=5), n=50)
    assert [i for i, c in enumerate(out) if c[0][0] == 0] == list(range(4, 50, 5))
    s, out = draw(DirectionProfile(delay_ms=10, corrupt_pct=3))
    bad = [c[0][1] for c in out if c[0][1]]
    assert len(bad) / len(out) == pytest.approx(0.03, abs=0.005) and all(b > 0 for b in bad)


def test_fifo_order_never_reorders_and_netem_order_does():
    for order, reorders in (("fifo", False), ("netem", True)):
        _, out = draw(DirectionProfile(delay_ms=50, jitter_ms=20, order=order), n=5000)
        due = np.array([i * MS + c[0][0] for i, c in enumerate(out)])
        assert bool(np.any(np.diff(due) < 0)) == reorders


def test_schedule_steps_and_ramps():
    p = DirectionProfile(delay_ms=200, schedule=(Step(5.0, 300.0), Step(10.0, 100.0, ramp_s=5.0)))
    assert [p.base_delay_ms(t) for t in (0.0, 4.99, 5.0, 9.9, 10.0, 12.5, 15.0, 60.0)] == \
        [200, 200, 300, 300, 300, 200, 100, 100]
    assert p.max_base_delay_ms() == 300


def test_trace_is_replayed_sample_and_hold():
    p = profiles.load("trace")
    tr = p.forward.trace
    assert p.forward.base_delay_ms(0.0) == tr[0][1]
    assert p.forward.base_delay_ms(tr[3][0] + 0.01) == tr[3][1]
    assert p.forward.base_delay_ms(1e6) == tr[-1][1]


def test_same_seed_same_fates_and_directions_independent():
    p = profiles.load("intercontinental")
    a, b = p.sampler("forward"), p.sampler("forward")
    sa = [a.sample(i * 10 * MS) for i in range(3000)]
    assert sa == [b.sample(i * 10 * MS) for i in range(3000)]
    back = p.sampler("backward")
    assert sa != [back.sample(i * 10 * MS) for i in range(3000)]


def test_playout_covers_the_largest_forward_delay_and_jitter():
    dt = 10 * MS
    assert profiles.playout_ticks(profiles.load("paper"), dt) == 21       # 200 ms + 2 ms margin
    assert profiles.playout_ticks(profiles.load("paper"), MS) == 202
    assert profiles.playout_ticks(profiles.load("time-varying"), dt) == 31
    assert profiles.playout_ticks(profiles.load("jitter"), dt) == 25      # playout_ms = 240


@pytest.mark.parametrize("name", sorted(REQUIRED))
def test_offline_run_accounts_for_every_message(name):
    r = simulate(Scenario().with_overrides({"timing.duration_s": 5.0}), profile=profiles.load(name))
    c = r.counts
    for d in ("fwd", "bwd"):
        copies = c[f"{d}_sent"] - c[f"{d}_dropped"] + c[f"{d}_duplicated"]
        assert copies == c[f"{d}_delivered"] + c[f"{d}_invalid"] + c[f"{d}_in_flight"]
    assert np.all(np.isfinite(r.master["W_plus_J"]))
