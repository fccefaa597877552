"""Analysis of runs: a recording's summary, a soak run's verdict, the paper's experiments,
the round-trip estimate against the applied delays.

Nothing here is a core: the cores in ``tdpc_net`` import none of these modules
(tests/test_layout.py).
"""
