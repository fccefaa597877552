"""The exit statuses of every ``tdpc-net`` command (the README's "Exit status" table)."""

#: the command did what it was asked (``soak``: every run passed; ``compare``: every cell ran)
OK = 0
#: a run ran and failed: a soak run judged failed, a compare cell that could not run, a map whose
#: Dask scheduler was lost or unreachable or one of whose processes died, a demo that lost a process, was stopped early, or could
#: not account for every message
FAILED = 1
#: bad input, nothing ran: command line, scenario, profile, output path, recording, Zenoh config
BAD_INPUT = 2
#: the run's other processes or its start message never came (``--start-timeout``)
NO_PEERS = 3
#: refused: a master started into a run that is already running (its controller state is gone)
REFUSED = 4
#: an unexpected error inside tdpc-net (a bug: the traceback is printed)
INTERNAL = 5
#: stopped by Ctrl-C before the command could finish its own shut-down
INTERRUPTED = 130

TABLE = (
    (OK, "done: the command did what it was asked (soak: every run passed; compare: every cell ran)"),
    (FAILED, "a run failed: a soak run judged failed, a compare cell that could not run, a map whose "
             "Dask scheduler was lost or unreachable or one of whose processes died (run it again: it "
             "resumes), or a demo that lost a "
             "process, was stopped early or could not account for every message"),
    (BAD_INPUT, "bad input, nothing ran: command line, scenario, profile, output path, "
                "recording file, Zenoh configuration"),
    (NO_PEERS, "the run's other processes or its start message did not come within --start-timeout"),
    (REFUSED, "refused: a master started into a run that is already running"),
    (INTERNAL, "an unexpected error in tdpc-net (a bug; the traceback is printed)"),
    (INTERRUPTED, "interrupted by Ctrl-C before the command could shut down by itself"),
)
