"""Helpers for tests with real processes: a demo launcher as a child process group, and
recordings checked with Rerun's own ``rerun rrd verify``."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from tdpc_net.io import readback
from tdpc_net.runtime.child import command


class Demo:
    """``tdpc-net demo`` as a child process group, with its stderr read line by line."""

    def __init__(self, *args: str, env: dict[str, str | None] | None = None):
        # CI=1: a Rerun viewer started by the demo sends no usage analytics from a test;
        # ``env``: variables to set, or (None) to remove
        environment = {**os.environ, "CI": "1"}
        for key, value in (env or {}).items():
            environment.pop(key, None)
            if value is not None:
                environment[key] = value
        self.proc = subprocess.Popen(
            [*command(), "demo", *args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, start_new_session=True, env=environment)
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_line(self, pattern: str, timeout: float = 30.0) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for line in self.lines:
                    if (m := rx.search(line)):
                        return m
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._reader.is_alive()):
                    raise AssertionError(f"no line matching {pattern!r}; stderr:\n" + "\n".join(self.lines))
                self._cond.wait(min(left, 0.5))

    def child_pids(self) -> dict[str, int]:
        """The children's pids, the newest of each role (a restarted one replaces its predecessor)."""
        return {m.group(1): int(m.group(2)) for line in self.lines
                if (m := re.match(r"(master|slave|relay|device|robot) pid (\d+)", line))}

    def stranger_config(self):
        """A Zenoh peer of no role, connected to every process of the run (for tests that put on its keys)."""
        import json

        import zenoh
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        conf.insert_json5("connect/endpoints", json.dumps(list(self.child_endpoints().values())))
        return conf

    def child_endpoints(self) -> dict[str, str]:
        return {m.group(1): m.group(2) for line in self.lines
                if (m := re.match(r"(master|slave|relay|device|robot) pid \d+ on (tcp/\S+)", line))}

    def finish(self, timeout: float = 120.0) -> tuple[int, str]:
        # stderr belongs to the reader thread; the summary on stdout is a few kB,
        # well inside the pipe's buffer, so it can be read after the exit
        self.proc.wait(timeout=timeout)
        out = self.proc.stdout.read()
        self._reader.join(timeout=5)
        return self.proc.returncode, out

    def kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait(timeout=10)


RERUN = str(Path(sys.executable).parent / "rerun")


def verified(path: Path) -> readback.Recorded:
    """``rerun rrd verify`` passes, and the file reads back."""
    p = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return readback.read(path)


def put_as_stranger(d: Demo, key: str, t0: int, frames, rounds: int = 20) -> None:
    """From a peer of no role, once the run's own source on ``key`` is heard (its identity pinned, 1 s
    after the grid's start ``t0``): ``rounds`` rounds of ``frames(seq)``, each a list of raw frames."""
    import zenoh

    with zenoh.open(d.stranger_config()) as z:
        pub = z.declare_publisher(key)
        deadline = time.monotonic() + 5
        while not pub.matching_status.matching:          # a condition, not a sleep
            if time.monotonic() > deadline:
                raise AssertionError(f"no subscriber of {key} matched within 5 s")
            threading.Event().wait(0.01)
        threading.Event().wait(max(t0 + 1_000_000_000 - time.time_ns(), 0) / 1e9)
        for seq in range(rounds):
            for frame in frames(seq):
                pub.put(frame)
