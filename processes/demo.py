#!/usr/bin/env python3
"""``tdpc-net demo``: the demo launcher: master, slave and relay as three processes, one run.

A thin entry point for a checkout: ``processes/demo.py ARGS…`` is ``tdpc-net demo ARGS…``
(the code is ``tdpc_net.runtime``; ``tdpc-net demo --help`` lists the arguments).
"""

import sys

from tdpc_net.runtime.cli import main

if __name__ == "__main__":
    sys.exit(main(["demo", *sys.argv[1:]]))
