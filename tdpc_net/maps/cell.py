"""One map cell: a pure function of (scenario, profile, seed) to the run's metrics, and its key.

A cell is the offline simulator through the profile's sampler (or the scenario's
constant delays), judged by the run's verdict (docs/metrics.md) — stopped once it is
unstable, run on to a longer window at the boundary (:mod:`.verdict`): nothing else goes
in, so a worker needs only the installed package, and the same cell gives the same
metrics on any machine (the plants are exact to the bit, docs/design.md §3.2).  Its
key hashes the scenario, the profile's identity (a shipped name, or a file's path
and bytes), the seed and the package's version: a finished cell is never run again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tdpc_net

from .. import profiles
from ..scenario import Scenario, to_dict
from ..simulator import with_profile_delays
from .verdict import WINDOW_S, VerdictWindow, judged

#: what a cell keeps of a run's metrics: every scalar of :func:`tdpc_net.metrics.compute`
SCALARS = (bool, int, float, str, type(None))


@dataclass(frozen=True)
class CellSpec:
    """What one cell runs: the scenario (its overrides applied), a profile or None, a seed or None.

    ``seed`` replaces the profile's own (a stochastic profile, ``--seeds``); None keeps it.
    ``verdict_window_s``: the run a boundary cell's ``stable`` is judged on
    (:mod:`tdpc_net.maps.verdict`).
    """

    scenario: Scenario
    profile: str | None = None
    seed: int | None = None
    verdict_window_s: float = WINDOW_S

    def __post_init__(self) -> None:
        VerdictWindow(self.verdict_window_s)        # a bad window is named before anything runs

    def key(self) -> str:
        """The hash of everything the cell's result depends on."""
        ident = {"scenario": to_dict(self.scenario), "profile": _profile_identity(self.profile), "seed": self.seed,
                 "verdict_window_s": self.verdict_window_s, "version": tdpc_net.__version__}
        return hashlib.sha256(json.dumps(ident, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:24]


def run_cell(spec: CellSpec) -> dict[str, Any]:
    """Simulate the cell, judge it (:func:`tdpc_net.maps.verdict.judged`) and return its metrics' scalars."""
    sc, prof = spec.scenario, None
    if spec.profile is not None:
        prof = profiles.load(spec.profile)
        if spec.seed is not None:
            prof = dataclasses.replace(prof, seed=spec.seed)
        sc = with_profile_delays(sc, prof)
    m = judged(sc, profile=prof, window=VerdictWindow(spec.verdict_window_s))
    return {k: v for k, v in m.items() if isinstance(v, SCALARS)}


def _profile_identity(profile: str | None) -> Any:
    if profile is None:
        return None
    path = Path(profile)
    if path.is_file():                    # a file: what it says, wherever it lies
        return {"file": str(path.resolve()), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    return {"shipped": profile}

