"""Running a map's missing cells on a Dask distributed cluster (the ``dask`` extra).

``--dask ADDRESS`` connects to a running scheduler (``tcp://127.0.0.1:8786``; its
workers started by ``dask worker ADDRESS``); ``--dask local`` starts a
``LocalCluster`` of ``workers`` processes, one thread each, on 127.0.0.1 with no
dashboard.  A cell is pure, so each is one task keyed by the cell's key: a worker
that dies takes its tasks with it and the scheduler runs them elsewhere (up to its
``allowed-failures``), and the map ends with the same table.  A lost scheduler, or
one that cannot be reached, is an :class:`~tdpc_net.maps.executor.ExecutorError` that
says the map resumes from its cache when the same command is run again.

``distributed`` is imported when the executor connects, so the package works without it.
"""

from __future__ import annotations

import logging
from concurrent.futures import CancelledError
from typing import TYPE_CHECKING, Any, Mapping

from ..scenario import ScenarioError
from .cell import CellSpec, run_cell
from .executor import RESUME_HINT, Arriving, ExecutorError

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

#: ``--dask local``: a cluster of this machine's processes, started for the map
LOCAL = "local"
#: what a user without the extra is told
INSTALL_HINT = "pip install 'tdpc-net[dask]'"
#: what a lost map is told


def require_distributed() -> None:
    """Raise :class:`~tdpc_net.scenario.ScenarioError` (bad input: exit 2) naming the extra, if ``distributed``
    is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ScenarioError(f"--dask needs Dask's distributed package, which is not installed: "
                            f"{INSTALL_HINT}") from None


def task_key(cell_key: str) -> str:
    """A cell's Dask task key: the same cell is the same task on any client of a scheduler."""
    return f"tdpc-cell-{cell_key}"


class DaskExecutor:
    """The cells as tasks on a Dask cluster: a scheduler's address, or ``"local"``.

    Connects on the first :meth:`map_unordered` that has a cell to run (or on
    :meth:`connect`), and stays connected until :meth:`close`.

    Parameters
    ----------
    address
        A scheduler's address (``tcp://127.0.0.1:8786``), or ``"local"`` for a
        ``LocalCluster`` started here and stopped by :meth:`close`.
    workers
        With ``"local"``: its worker processes (one thread each).
    retries
        How many times a cell that raised is tried again (a worker that dies is the
        scheduler's to handle: its tasks are rescheduled).
    connect_timeout_s
        How long to wait for the scheduler, at the start and after a lost connection.
    """

    def __init__(self, address: str, *, workers: int = 1, retries: int = 2, connect_timeout_s: float = 10.0):
        require_distributed()
        if not address:
            raise ScenarioError("--dask: give a scheduler's address (tcp://HOST:PORT) or 'local'")
        if workers < 1:
            raise ScenarioError(f"--dask local: {workers} workers: need at least 1")
        if retries < 0:
            raise ValueError(f"retries = {retries}: cannot be negative")
        self.address, self.workers, self.retries = address, workers, retries
        self.connect_timeout_s = connect_timeout_s
        self.where = (f"a local Dask cluster of {workers} worker{'s' if workers > 1 else ''}" if address == LOCAL
                      else f"the Dask cluster at {address}")
        self._cluster: LocalCluster | None = None
        self._client: Client | None = None
        self._lost = False

    def connect(self) -> Client:
        """The client (connected once): to ``address``, or to a ``LocalCluster`` started for it."""
        if self._client is not None:
            return self._client
        from distributed import Client, LocalCluster

        # a connection the scheduler closed is logged at INFO with its traceback (distributed's own
        # _background_send): a lost scheduler is said once, by ExecutorError, not as a traceback
        logging.getLogger("distributed.batched").setLevel(logging.WARNING)
        if self.address == LOCAL:
            self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                         host="127.0.0.1", dashboard_address=None)
            target: Any = self._cluster
        else:
            target = self.address
        try:
            self._client = Client(target, timeout=self.connect_timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise ExecutorError(f"cannot reach the Dask scheduler at {self.address} "
                                f"within {self.connect_timeout_s:g} s: {exc}") from exc
        return self._client

    def map_unordered(self, todo: Mapping[str, CellSpec]) -> Arriving:
        """Submit every cell of ``todo`` as a pure task keyed by the cell; yield each as it completes."""
        if not todo:
            return
        from distributed import as_completed
        from distributed.comm.core import CommClosedError
        from distributed.scheduler import KilledWorker

        client = self.connect()
        cell_of = {task_key(k): k for k in todo}
        futures = [client.submit(run_cell, s, key=task_key(k), pure=True, retries=self.retries)
                   for k, s in todo.items()]
        # this client's loop, not the process's default client's (a test's, say): the futures are its
        for f in as_completed(futures, loop=client.loop):    # those not taken are released as it closes
            try:
                metrics = f.result()
            except KilledWorker as exc:                   # the cell took down worker after worker
                n = exc.allowed_failures + 1
                raise ExecutorError(f"cell {cell_of[f.key]}: {n} worker{'s' if n > 1 else ''} died running it "
                                    f"(the last {exc.last_worker.address}; out of memory?); the cells that "
                                    "finished are in the map's cache") from None
            except Exception as exc:
                # lost: the futures cancelled, a result cut mid-fetch, or the client no longer running
                if not isinstance(exc, (CancelledError, CommClosedError)) and client.status == "running":
                    raise                                 # the cell's own error, as on this machine
                self._lost = True
                raise ExecutorError(f"lost the Dask scheduler at {self.address}; {RESUME_HINT}") from None
            yield cell_of[f.key], metrics

    def close(self) -> None:
        """Disconnect; stop the ``LocalCluster`` if this executor started one."""
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        if client is not None:
            # a client whose scheduler is gone logs its cancelled reconnection as an error: said already
            quiet = logging.getLogger("distributed.client")
            was, quiet.disabled = quiet.disabled, self._lost or quiet.disabled
            try:
                client.close(timeout=self.connect_timeout_s)
            finally:
                quiet.disabled = was
        if cluster is not None:
            cluster.close(timeout=self.connect_timeout_s)

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
