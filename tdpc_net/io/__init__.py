"""Files and streams: the Rerun recording of a run and the loops' spools.

Nothing here is a core: these modules write and read files.  The cores in
``tdpc_net`` import none of them (tests/test_layout.py).
"""
