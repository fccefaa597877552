"""The README's set-up commands are the ones CI runs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    commands = [line.strip() for line in readme.splitlines() if line.startswith("    python3 -m venv")]
    assert len(commands) == 2, commands
    assert commands[0].endswith("tdpc-net demo")
    assert commands[1].endswith("pytest -q --all-tiers")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert commands[1] in ci.splitlines()


def test_the_exit_status_table_is_the_codes_one():
    import re

    from tdpc_net.runtime import exit_status
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Exit status", 1)[1].split("\n## ", 1)[0]
    rows = [int(m.group(1)) for m in re.finditer(r"^\| (\d+) \|", section, flags=re.M)]
    assert rows == [code for code, _ in exit_status.TABLE]
