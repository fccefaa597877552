"""A reported plant: its readings in sequence, the commands they name, its timeout (tdpc_net.readings)."""

from tdpc_net.readings import HISTORY, ReportedPlant, SentHistory, SequencedReadings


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


def test_a_reading_names_a_command_sent_and_one_not_sent_yet_or_forgotten_is_counted_as_zero():
    sent = SentHistory()
    sent.put(3, 0.5)
    sent.put(3 + HISTORY, 0.7)                          # the same place in the ring, a history later
    assert sent.named(-1, 10) == 0.0 and sent.n_unknown == 0        # before any command: nothing, not unknown
    assert sent.named(3 + HISTORY, 4 + HISTORY) == 0.7
    assert sent.named(5, 5) == 0.0 and sent.n_unknown == 1          # the slot being sent: not applied yet
    assert sent.named(3, 4 + HISTORY) == 0.0 and sent.n_unknown == 2   # older than the history


def test_a_reported_plant_is_lost_after_its_timeout_and_hands_its_work_over_once():
    p = ReportedPlant(dt_s=0.01, timeout_s=0.05)
    assert p.timeout_ticks == 5
    p._heard(7, 0.25)
    p._heard(8, -0.5)
    assert (p.heard_tick, p.n_states) == (8, 2) and p._drain_work_J() == -0.25 and p._drain_work_J() == 0.0
    assert not p.lost(13) and p.lost(14)
    list(p.in_sequence([(9, "x")]))
    p.restarted()
    assert p.n_restarts == 1 and list(p.in_sequence([(0, "y")])) == [(0, "y")]
