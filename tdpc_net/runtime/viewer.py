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


#: what to try when the viewer exits at once, by what its last line says
HINTS = (("R32Float", "its GPU adapter cannot draw here (Mesa's llvmpipe?): try WGPU_BACKEND=vulkan "
                      "(Mesa's lavapipe, Debian's mesa-vulkan-drivers)"),)
DEFAULT_HINT = "no display here? Record headless and open the .rrd later, or try --web"


class Viewer:
    """A Rerun viewer this run started on 127.0.0.1, its stderr kept in ``log_path``.

    Attributes
    ----------
    url : where the SDK sends the recording (``rerun+http://127.0.0.1:PORT/proxy``).
    web_url : the page of the web viewer; None for the native one.
    """

    def __init__(self, kind: str, log_path: Path):
        grpc_port, web_port = free_ports(2)
        cmd = [rerun_binary(), "--bind", "127.0.0.1", "--port", str(grpc_port)]
        self.kind, self.log_path, self.web_url = kind, log_path, None
        if kind == "web":
            cmd += ["--serve-web", "--web-viewer-port", str(web_port)]
            self.web_url = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp://127.0.0.1:{grpc_port}/proxy"
        else:
            cmd += ["--expect-data-soon"]
        self.url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        # its own session: Ctrl-C in the terminal goes to the launcher, which stops the web server
        # when it ends; the native viewer outlives the run
        with open(log_path, "ab") as err:
            self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
                                         start_new_session=True)
        self._reported = False
        port = web_port if kind == "web" else grpc_port
        deadline = time.monotonic() + VIEWER_START_S      # announce it once it is listening
        while self.proc.poll() is None and time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.05)
        if self.proc.poll() is not None:
            self._reported = True
            raise FileNotFoundError(f"the Rerun viewer exited at start (status {self.proc.returncode}): "
                                    f"{self.last_line() or 'it said nothing'}; {self.hint()}")

    def last_line(self) -> str:
        """The last line the viewer wrote to its stderr ('' if none)."""
        try:
            lines = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        return next((line.strip() for line in reversed(lines) if line.strip()), "")

    def hint(self) -> str:
        """What to try, from the viewer's last line."""
        last = self.last_line()
        return next((h for key, h in HINTS if key in last), DEFAULT_HINT)

    def exited(self) -> str | None:
        """Once, when the viewer has exited during the run: what it last said and what to try."""
        if self._reported or self.proc.poll() is None:
            return None
        self._reported = True
        said = f"{self.kind} viewer pid {self.proc.pid} exited (status {self.proc.returncode})"
        if self.proc.returncode == 0:                 # closed by its user
            return said
        return f"{said}: {self.last_line() or 'it said nothing'}; {self.hint()}"
