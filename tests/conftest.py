import pytest

from tdpc_net.scenario import Scenario


@pytest.fixture
def paper() -> Scenario:
    return Scenario()
