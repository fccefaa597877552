"""The README's set-up commands are the ones CI runs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    commands = [line.strip() for line in readme.splitlines() if line.startswith("    python3 -m venv")]
    assert len(commands) == 2, commands
    assert commands[0].endswith("tdpc-net demo")
    # every tier: the fast one on every core, then the timed ones one test at a time
    assert commands[1].endswith("pytest -q -n auto && .venv/bin/python -m pytest -q -m 'realtime or netns'")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    # run as it stands, a failure anywhere in it failing CI (set -e does not stop inside an && list)
    assert any(line.startswith(f"{commands[1]} || {{ status=$?;") for line in ci.splitlines())


def test_the_exit_status_table_is_the_codes_one():
    import re

    from tdpc_net.runtime import exit_status
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Exit status", 1)[1].split("\n## ", 1)[0]
    rows = [int(m.group(1)) for m in re.finditer(r"^\| (\d+) \|", section, flags=re.M)]
    assert rows == [code for code, _ in exit_status.TABLE]


def _layout() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    return readme.split("## Layout", 1)[1].split("\n## ", 1)[0]


def test_the_layout_names_every_module_of_the_tree_and_nothing_else():
    import re
    named = set(re.findall(r"\b([a-z_0-9]+\.py)\b", _layout()))
    tree = {p.name for p in (ROOT / "tdpc_net").rglob("*.py") if p.name != "__init__.py"}
    scripts = {p.name for p in (ROOT / "processes").glob("*.py")} | {p.name for p in (ROOT / "tests").glob("*.py")}
    assert tree <= named, f"modules the README's Layout does not name: {sorted(tree - named)}"
    assert named <= tree | scripts, f"the Layout names files that do not exist: {sorted(named - tree - scripts)}"


def test_every_module_of_the_cores_has_its_test_module():
    cores = [p.stem for p in (ROOT / "tdpc_net").glob("*.py") if p.name not in ("__init__.py", "__main__.py")]
    missing = [m for m in cores if not (ROOT / "tests" / f"test_{m}.py").is_file()]
    assert not missing, missing


def test_the_performance_targets_are_the_benchs():
    import re

    from tdpc_net.runtime.bench import TARGETS
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Performance", 1)[1].split("\n## ", 1)[0]
    targets = [float(m.group(1)) for m in re.finditer(r"\| [≤≥] (\d+) ?(?:µs|× real time|s) \|", section)]
    assert targets == [TARGETS["master_step_median_us_max"], TARGETS["master_step_median_us_max"],
                       TARGETS["rtf_10ms_min"], TARGETS["rtf_1ms_min"], TARGETS["map_50x50_10ms_s_max"]]
