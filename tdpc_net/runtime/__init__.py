"""The runtime around the cores: everything that reads a clock, talks to Zenoh or writes run files.

``tdpc_net.runtime.cli`` is the ``tdpc-net`` command (also ``python -m tdpc_net``);
the master and slave processes are :mod:`.endpoint`, the relay :mod:`.relay`, the
demo launcher :mod:`.demo`.  The cores in ``tdpc_net`` never read time or the
network; the modules here do, and pass time to the cores as an argument.
"""
