"""JSON text of a run's results: stdout, the run files, the recordings' documents.

JSON has no NaN or infinity (docs/design.md §3.10): a missing number is ``null``,
an infinite one the string ``"inf"`` or ``"-inf"``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    raise TypeError(repr(o))


def dumps(obj: Any) -> str:
    """JSON for stdout and the run files.

    JSON has no NaN or infinity: a missing number (NaN, e.g. the prediction error of a
    controller that predicts nothing) is written as ``null``; an infinite value (a
    disabled cap, ``inf`` in a scenario) as the string ``"inf"`` or ``"-inf"``, which
    ``float()`` reads back (docs/metrics.md).
    """
    def clean(x: Any) -> Any:
        if isinstance(x, (float, np.floating)) and not math.isfinite(x):
            return None if math.isnan(x) else str(float(x))
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    return json.dumps(clean(obj), default=_json_default)
