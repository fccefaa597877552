"""Analysis of runs: a recording's summary, a soak run's verdict and its text, the paper's
experiments, the round-trip estimate against the applied delays, an offline run saved as a
recording.

Nothing here is a core: the cores in ``tdpc_net`` import none of these modules, and
they read and write recordings through :mod:`tdpc_net.io` (tests/test_layout.py).
"""
