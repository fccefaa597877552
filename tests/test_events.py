"""The launcher's event log: the summary's texts, each stamped on arrival."""

import json

from tdpc_net.io.json_text import dumps
from tdpc_net.runtime.events import EventLog


def test_each_event_is_stamped_by_the_clock_when_it_is_added():
    ticks = iter([100, 250, 400])
    log = EventLog(clock_ns=lambda: next(ticks))
    log.append("started all three, t0 = 50")
    log.extend(["fault: slave lost (liveliness) at t = 0.00 s", "fault: slave back (liveliness) at t = 0.00 s"])
    assert log == ["started all three, t0 = 50", "fault: slave lost (liveliness) at t = 0.00 s",
                   "fault: slave back (liveliness) at t = 0.00 s"]
    assert log.timed() == [(100, log[0]), (250, log[1]), (400, log[2])]


def test_it_is_the_summary_s_list_of_texts_in_json():
    log = EventLog(clock_ns=lambda: 7)
    log.append("stopping: SIGTERM to the children")
    assert json.loads(dumps({"events": log})) == {"events": ["stopping: SIGTERM to the children"]}
