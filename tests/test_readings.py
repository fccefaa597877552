"""A reported plant's readings in sequence (tdpc_net.readings)."""

from tdpc_net.readings import SequencedReadings


def test_readings_come_in_sequence_with_the_stale_dropped_and_the_gaps_counted():
    r = SequencedReadings()
    assert list(r.in_sequence([(2, "c"), (0, "a")])) == [(0, "a"), (2, "c")]     # sorted; 1 never came
    assert list(r.in_sequence([(1, "b"), (2, "c"), (3, "d")])) == [(3, "d")]      # 1 and 2 older than the newest
    assert (r.n_stale, r.n_gaps) == (2, 1)


def test_a_new_process_starts_its_sequence_afresh():
    r = SequencedReadings()
    list(r.in_sequence([(700, "x")]))
    r.restart_sequence()
    assert list(r.in_sequence([(0, "y"), (1, "z")])) == [(0, "y"), (1, "z")] and r.n_stale == 0
