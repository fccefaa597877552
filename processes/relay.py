#!/usr/bin/env python3
"""``tdpc-net relay``: the relay process: the network between master and slave, delays from a profile.

A thin entry point for a checkout: ``processes/relay.py ARGS…`` is ``tdpc-net relay ARGS…``
(the code is ``tdpc_net.runtime``; ``tdpc-net relay --help`` lists the arguments).
"""

import sys

from tdpc_net.runtime.cli import main

if __name__ == "__main__":
    sys.exit(main(["relay", *sys.argv[1:]]))
