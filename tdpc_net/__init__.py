"""tdpc-net: predictive Time Domain Passivity Control for delayed teleoperation.

The modules of this package are the *cores*: plain classes stepped with explicit
inputs, no clock and no network inside.  ``processes/`` wraps them in drivers.
"""

__version__ = "0.1.0"
