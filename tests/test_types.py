"""The type checker over the package, and what it holds the recorders to (docs/architecture.md, "Types")."""

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def mypy(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_the_package_type_checks_at_the_strictness_of_pyproject():
    p = mypy()                                 # [tool.mypy] of pyproject.toml: files, strictness
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.startswith("Success: no issues found")


def test_a_recorder_with_a_wrong_signature_is_reported(tmp_path):
    fixture = tmp_path / "wrong_recorder.py"
    fixture.write_text(textwrap.dedent("""
        import numpy as np
        from tdpc_net.io.recorder import Recorder
        from tdpc_net.io.rerun_writer import TickTable
        from tdpc_net.io.spool import SpoolWriter

        class Forgetful:
            '''A recorder whose document drops the markdown keyword, and whose queue takes one timeline.'''
            def names(self, path: str, names: list[str]) -> None: ...
            def document(self, path: str, text: str) -> None: ...
            def queue(self, path: str, values: np.ndarray, *, tick: np.ndarray | None = None) -> None: ...
            def pump(self) -> bool: return False
            def drain(self) -> None: ...

        right: Recorder = SpoolWriter("x.spool")
        wrong: Recorder = Forgetful()
        TickTable(Forgetful(), "master", 10_000_000, 10)
    """), encoding="utf-8")
    p = mypy("--config-file", str(ROOT / "pyproject.toml"), str(fixture))
    assert p.returncode == 1, p.stdout + p.stderr
    errors = [line for line in p.stdout.splitlines() if ": error:" in line]
    assert [int(line.split(":")[1]) for line in errors] == [16, 17], p.stdout    # the two uses, not the spool
    assert all('"Forgetful"' in line for line in errors)
    assert 'Following member(s) of "Forgetful" have conflicts' in p.stdout     # and where it drifted
    assert "def document(self, path: str, text: str, *, markdown: bool = ...) -> None" in p.stdout
