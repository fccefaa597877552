"""The tiers select what they say (tests/conftest.py): collection only, nothing runs."""

import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def collected(*args: str) -> tuple[set[str], str]:
    p = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                        "test_demo.py", "test_multihost.py", "test_pacing.py", *args],
                       capture_output=True, text=True, timeout=120, cwd=HERE)
    assert p.returncode in (0, 5), p.stdout + p.stderr
    return {Path(line.split("::")[0]).name for line in p.stdout.splitlines() if "::" in line}, p.stdout


def test_the_default_is_the_fast_tier_and_says_what_it_left_out():
    files, out = collected()
    assert files == {"test_pacing.py"}
    assert re.search(r"\d+ deselected", out)


def test_a_marker_selects_its_tier_and_all_tiers_selects_everything():
    assert collected("-m", "realtime")[0] == {"test_demo.py"}
    assert collected("-m", "netns")[0] == {"test_multihost.py"}
    assert collected("--all-tiers")[0] == {"test_demo.py", "test_multihost.py", "test_pacing.py"}
