"""Files and streams: the Rerun recording of a run and the loops' spools.

``entities`` says which record field goes to which entity, ``recorder`` is the
interface every writer implements, ``rerun_writer`` writes a ``.rrd``,
``readback`` reads one back, ``spool`` holds the paced loops' block files.
Nothing here is a core, and nothing here analyses a run: the cores import none
of these modules, and ``io`` imports nothing of ``analysis`` (tests/test_layout.py).
"""
