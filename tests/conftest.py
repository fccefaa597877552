"""Fixtures, and the test tiers (README, "Tests").

* fast (``pytest -q``): units, cores, simulator, offline sweeps, wire, profiles;
* ``realtime`` (``pytest -q -m realtime``): real processes over real Zenoh, the
  real-time demos — every test that uses the ``demo`` fixture is one;
* ``netns`` (``pytest -q -m netns``): needs root and network namespaces;
* ``pytest -q --all-tiers``: all of them in one process; ``.ci/run`` runs the fast
  tier on every core (``-n auto``, pytest-xdist), then ``-m 'realtime or netns'``
  one test at a time.

A ``-m`` expression given on the command line selects as pytest does; without one
(and without ``--all-tiers``) only the fast tier runs, and the summary says how
many tests of the other tiers were left out (not under ``-n``: there the workers
collect, and the summary is the controller's).
"""

from pathlib import Path

import pytest

from realrun import Demo, verified
from tdpc_net.scenario import Scenario

SLOW_TIERS = ("realtime", "netns")


def pytest_addoption(parser):
    parser.addoption("--all-tiers", action="store_true",
                     help="run every tier: fast, realtime and netns (the default runs the fast tier)")


def pytest_configure(config):
    config.addinivalue_line("markers", "realtime: real processes over real Zenoh, real-time demos")
    config.addinivalue_line("markers", "netns: needs root and network namespaces (several hosts)")
    config._tier_left_out = {}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "demo" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.realtime)
    if config.getoption("--all-tiers") or config.getoption("-m"):
        return
    keep, left = [], config._tier_left_out
    for item in items:
        tier = next((t for t in SLOW_TIERS if item.get_closest_marker(t)), None)
        if tier is None:
            keep.append(item)
        else:
            left[tier] = left.get(tier, 0) + 1
    if left:
        config.hook.pytest_deselected(items=[i for i in items if i not in keep])
        items[:] = keep


def pytest_terminal_summary(terminalreporter, config):
    left = config._tier_left_out
    if left:
        terminalreporter.write_line(
            "fast tier only: " + ", ".join(f"{n} {tier} tests not run" for tier, n in sorted(left.items()))
            + " (pytest --all-tiers runs every tier; -m realtime or -m netns one of them)")


@pytest.fixture
def paper() -> Scenario:
    return Scenario()


@pytest.fixture
def demo(tmp_path):
    """Start demos; each saves its recording under ``tmp_path`` unless told where."""
    started: list[tuple[Demo, Path]] = []

    def start(*args: str, env: dict[str, str | None] | None = None) -> Demo:
        if "--save" not in args:
            args = (*args, "--save", str(tmp_path / f"run{len(started)}.rrd"))
        d = Demo(*args, env=env)
        started.append((d, Path(args[args.index("--save") + 1])))
        return d
    yield start
    for d, _ in started:
        d.kill()
    for _, save in started:          # every recording a demo wrote is a valid one
        if save.exists():
            verified(save)
