"""Stability maps: two-dimensional sweeps of offline cells, run on this machine's cores or a Dask cluster,
cached, tabled.

``axes`` parses an axis (a scenario key, or ``round_trip_s``/``tf_s``/``tb_s``, as a
list or a range), ``cell`` is one map cell — a pure function of (scenario, profile,
seed) to its metrics, keyed by a hash of those and the package's version — ``cache``
keeps each finished cell in the output folder so that an interrupted map resumes,
``executor`` runs the missing cells side by side (``dask_executor``: on a Dask
cluster), ``table`` writes every cell's metrics as CSV and Parquet with the command
that made them, ``picture`` draws them (with matplotlib, an optional extra).  ``tdpc-net map``
(:mod:`tdpc_net.runtime.map_command`) is the command.
"""
