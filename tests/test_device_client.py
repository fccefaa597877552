"""docs/devices.md's complete device client, as it is in the page, as the device of a real run."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime      # real processes over real Zenoh (tests/conftest.py)

PAGE = Path(__file__).resolve().parent.parent / "docs" / "devices.md"


def client_source() -> str:
    """The one Python block under "A complete device client"."""
    section = PAGE.read_text(encoding="utf-8").split("## A complete device client", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    if len(blocks) != 1:
        raise AssertionError(f"{PAGE}: expected one python block in the client's section, found {len(blocks)}")
    return blocks[0]


def test_the_client_imports_nothing_of_tdpc_net():
    imports = re.findall(r"^(?:import|from) ([\w., ]+)", client_source(), flags=re.M)
    modules = {m.strip().split(".")[0] for line in imports for m in line.split(",")}
    assert modules == {"argparse", "json", "math", "random", "time", "zlib", "msgpack", "zenoh"}


def test_the_page_s_client_is_the_device_of_a_real_run(demo, tmp_path):
    script = tmp_path / "device_client.py"
    script.write_text(client_source(), encoding="utf-8")
    session = "device-client-" + os.urandom(3).hex()
    d = demo("--set", "master.device=external", "--device", "none", "--duration", "6", "--json",
             "--session", session, "--out", str(tmp_path / "out"))
    master = d.wait_line(r"^master pid \d+ on (tcp/\S+)").group(1)
    client = subprocess.Popen([sys.executable, str(script), "--session", session, "--connect", master,
                               "--seconds", "30"], start_new_session=True)
    try:
        rc, out = d.finish()
    finally:
        os.killpg(client.pid, signal.SIGKILL)
        client.wait()
    m = json.loads(out)
    dev = m["device"]["master"]
    assert rc == 0 and m["stable"] and m["passive"], m.get("events")
    assert "process" not in m["device"]                      # no emulated device was started
    assert dev["rx"]["invalid"] == 0 and dev["unknown_force"] == 0
    assert dev["states"] >= 0.8 * 6 * 1000                   # the client's 1 kHz, nearly all of the run
    # the run may begin before the client is connected: silent at most at the start, then never again
    assert [e["device"] for e in m["device"]["events"]] in ([], ["lost", "back"])
    assert all(e["tick"] < 200 for e in m["device"]["events"])
    assert m["peak_v_m_mps"] > 0.1                           # the handle moved
