"""Drivers around the cores: everything that reads a clock or (later) talks to Zenoh.

``processes.cli`` is the ``tdpc-net`` command.  The cores in ``tdpc_net`` never
read time; the commands here measure wall time and print.
"""
