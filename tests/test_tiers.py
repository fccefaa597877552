"""The tiers select what they say (tests/conftest.py): collection only, nothing runs."""

import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


FILES = ("test_demo.py", "test_multihost.py", "test_pacing.py", "test_round_trip.py")
#: test_round_trip.py has no module mark: its one test with the demo fixture is realtime by that
DEMO_FIXTURE_TEST = "test_a_real_run_records_an_estimate_that_follows_the_profile_s_delay_step"


def collected_ids(*args: str) -> tuple[set[str], str]:
    p = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                        *FILES, *args], capture_output=True, text=True, timeout=120, cwd=HERE)
    assert p.returncode in (0, 5), p.stdout + p.stderr
    return {line.split("/")[-1] for line in p.stdout.splitlines() if "::" in line}, p.stdout


def collected(*args: str) -> tuple[set[str], str]:
    ids, out = collected_ids(*args)
    return {i.split("::")[0] for i in ids}, out


def test_the_default_is_the_fast_tier_and_says_what_it_left_out():
    ids, out = collected_ids()
    assert {i.split("::")[0] for i in ids} == {"test_pacing.py", "test_round_trip.py"}
    assert f"test_round_trip.py::{DEMO_FIXTURE_TEST}" not in ids            # it uses the demo fixture
    assert any(i.startswith("test_round_trip.py::") for i in ids)           # its offline tests stay
    assert re.search(r"\d+ deselected", out) and "realtime tests not run" in out


def test_a_marker_selects_its_tier_and_all_tiers_selects_everything():
    ids, _ = collected_ids("-m", "realtime")
    assert {i.split("::")[0] for i in ids} == {"test_demo.py", "test_round_trip.py"}
    assert [i for i in ids if i.startswith("test_round_trip.py")] == [f"test_round_trip.py::{DEMO_FIXTURE_TEST}"]
    assert collected("-m", "netns")[0] == {"test_multihost.py"}
    assert collected("--all-tiers")[0] == set(FILES)
