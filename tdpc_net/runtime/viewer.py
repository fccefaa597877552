"""The Rerun viewer of a live run: the native viewer or the web viewer, bound to 127.0.0.1."""

from __future__ import annotations

import socket
import subprocess
import time
from pathlib import Path

from .transport import free_ports


VIEWER_START_S = 10.0


def rerun_binary() -> str:
    """The Rerun viewer binary of rerun-sdk (not the Python wrapper, so that stopping it stops it)."""
    import rerun_cli
    binary = Path(rerun_cli.__file__).parent / "rerun"
    if not binary.exists():
        raise FileNotFoundError(f"{binary}: the Rerun viewer binary of rerun-sdk is missing")
    return str(binary)


def start_viewer(kind: str, events: list[str]) -> tuple[subprocess.Popen, str, str | None]:
    """A Rerun viewer on 127.0.0.1: (process, SDK url, web url or None)."""
    grpc_port, web_port = free_ports(2)
    cmd = [rerun_binary(), "--bind", "127.0.0.1", "--port", str(grpc_port)]
    web = None
    if kind == "web":
        cmd += ["--serve-web", "--web-viewer-port", str(web_port)]
        web = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp://127.0.0.1:{grpc_port}/proxy"
    else:
        cmd += ["--expect-data-soon"]
    # its own session: Ctrl-C in the terminal goes to the launcher, which stops the web server
    # when it ends; the native viewer outlives the run
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    events.append(f"{kind} viewer pid {proc.pid}")
    deadline = time.monotonic() + VIEWER_START_S      # announce it once it is listening
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", web_port if web else grpc_port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.05)
    if proc.poll() is not None:
        raise FileNotFoundError(f"the Rerun viewer exited at start (status {proc.returncode}): "
                                "no display here? Record headless and open the .rrd later")
    return proc, f"rerun+http://127.0.0.1:{grpc_port}/proxy", web
