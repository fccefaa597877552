from pathlib import Path

import pytest

from realrun import Demo, verified
from tdpc_net.scenario import Scenario


@pytest.fixture
def paper() -> Scenario:
    return Scenario()


@pytest.fixture
def demo(tmp_path):
    """Start demos; each saves its recording under ``tmp_path`` unless told where."""
    started: list[tuple[Demo, Path]] = []

    def start(*args: str) -> Demo:
        if "--save" not in args:
            args = (*args, "--save", str(tmp_path / f"run{len(started)}.rrd"))
        d = Demo(*args)
        started.append((d, Path(args[args.index("--save") + 1])))
        return d
    yield start
    for d, _ in started:
        d.kill()
    for _, save in started:          # every recording a demo wrote is a valid one
        if save.exists():
            verified(save)
