"""``python -m tdpc_net``: the ``tdpc-net`` command, as the launcher starts its children."""

import sys

from tdpc_net.runtime.cli import main

sys.exit(main())
