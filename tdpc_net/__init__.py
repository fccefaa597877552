"""tdpc-net: predictive Time Domain Passivity Control for delayed teleoperation.

The modules of this package are the *cores*: plain classes stepped with explicit
inputs, no clock and no network inside.  :mod:`tdpc_net.runtime` wraps them in
processes and commands; ``docs/design.md`` is the design reference.
"""

__version__ = "0.1.0"
