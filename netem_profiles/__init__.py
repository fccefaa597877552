"""The shipped delay profiles (``*.toml``, ``trace.csv``): package data, installed as
``tdpc_net.netem_profiles`` and read through :mod:`importlib.resources` by
:func:`tdpc_net.profiles.load`.  The format is in the docstring of :mod:`tdpc_net.profiles`.
"""
