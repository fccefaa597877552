"""The passivity controllers: the interface, the catalog and registry, every controller and its parts.

``interface`` is what the cores call (:class:`~tdpc_net.controllers.interface.MasterControl`,
:class:`~tdpc_net.controllers.interface.SlaveControl`); ``catalog`` what the
scenario and the metrics know of each controller (data, no controller
imported); ``registry`` builds a scenario's two sides.  The controllers:
``ptdpc`` (the paper's Table I schemes on the predictive observer, with its
parts ``estimator``, ``predictor``, ``observer``, ``table1``), ``ptdpc_anchored``
(the default), ``tdpn``, ``wave`` (with ``lowpass``).  docs/design.md §3.12.
"""
