#!/usr/bin/env python3
"""``tdpc-net slave``: the slave process: robot arm, velocity loop and environment.

A thin entry point for a checkout: ``processes/slave.py ARGS…`` is ``tdpc-net slave ARGS…``
(the code is ``tdpc_net.runtime``; ``tdpc-net slave --help`` lists the arguments).
"""

import sys

from tdpc_net.runtime.cli import main

if __name__ == "__main__":
    sys.exit(main(["slave", *sys.argv[1:]]))
