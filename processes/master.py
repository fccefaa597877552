#!/usr/bin/env python3
"""``tdpc-net master``: the master process: operator, master device and the passivity controller.

A thin entry point for a checkout: ``processes/master.py ARGS…`` is ``tdpc-net master ARGS…``
(the code is ``tdpc_net.runtime``; ``tdpc-net master --help`` lists the arguments).
"""

import sys

from tdpc_net.runtime.cli import main

if __name__ == "__main__":
    sys.exit(main(["master", *sys.argv[1:]]))
