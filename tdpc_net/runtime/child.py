"""The command line that starts another ``tdpc-net`` process (a demo's children, a soak's demos)."""

from __future__ import annotations

import sys


def command(*argv: str) -> list[str]:
    """``tdpc-net ARGV…`` as this interpreter runs it.

    ``-P`` keeps the working directory off ``sys.path``: a folder named like a
    module of the package in the directory a run is started from cannot shadow
    the installed package in the children.
    """
    return [sys.executable, "-P", "-m", "tdpc_net", *argv]
