"""Where a run's populations train (the `parallel` config group; docs/clusters.md).

- `parallel=local` (the default): joblib's loky workers on this machine, `n_jobs` processes. Progress comes
  back through a multiprocessing manager's queue.
- `parallel=dask`: the workers of a dask.distributed cluster: a scheduler already running
  (`parallel.address`), SLURM jobs started through dask-jobqueue (`parallel.cluster=slurm`), or a
  LocalCluster of `n_jobs` single-threaded worker processes. Each task is submitted under a key made from
  the network and score keys it computes (countgrid.runs.keys), so the same work has the same name on any
  client; the scheduler reruns a task whose worker was lost (its `allowed-failures`), and one that raised
  up to `parallel.retries` times. Results (weights, losses, scores) come back to this process, which alone
  writes the store: the workers need no shared file system. Progress goes through dask's own event
  channel (Worker.log_event / Client.subscribe_topic), the workers' log records through
  Client.forward_logging. A task's arguments may hold the futures of earlier tasks (a Stage 2
  population those of its own stages): dask starts it once they are done.

Both backends take the same `Task`s and hand each result to the caller's callback as it finishes; the
local backend runs a batch to its end when it is submitted, the dask backend when the caller drains it,
so that dependent batches can be submitted first. The compiled core is built on a worker's first use of it
(countgrid.engines.compiled caches it per CPU), as in a local run; a worker that cannot build it fails
its task with the same message, turned into a config error here.

Kept free of dask at import: `parallel=local` and the default install need none of it.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import threading
import uuid
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable

from joblib import Parallel, delayed
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from countgrid.choices import CLUSTER_EXTRA
from countgrid.errors import InputError

log = logging.getLogger(__name__)


class ClusterError(InputError):
    """A cluster that cannot be reached or was lost: one line, exit 2 (what finished is in the store)."""


@dataclass
class Task:
    """One unit of work: function(*args, progress_queue=...) on a worker. `key` names the work (dask's task
    key); `work` is its share of the progress bar (network-sub-epochs)."""

    key: str
    function: Callable
    args: tuple
    work: int = 0


def _bar(label: str, total: int) -> tqdm:
    # The bar only where a terminal shows it (disable=None: not into a SLURM log file).
    return tqdm(total=total, desc=label, unit="net-sub-epoch", unit_scale=True, dynamic_ncols=True, disable=None)


def _indexed(index: int, function: Callable, args: tuple, progress) -> tuple[int, Any]:
    return index, function(*args, progress_queue=progress)


def _follow(queue, bar) -> None:
    try:
        while (count := queue.get()) is not None:
            bar.update(count)
    except (EOFError, OSError):  # the manager ended with a stopped run (a signal to the process group)
        pass


class Local:
    """joblib's loky workers on this machine: a batch runs to its end in `submit`."""

    overlaps = False  # a batch is finished when submit returns: dependent batches wait for it

    def __init__(self, n_jobs: int):
        self.n_jobs = n_jobs

    def submit(self, tasks: list[Task], done: Callable[[int, Any], None], label: str) -> None:
        """Run the tasks, calling done(i, result) in this process as each finishes."""
        # log lines written through the bar so they do not break it
        with multiprocessing.Manager() as manager, logging_redirect_tqdm(), \
                _bar(label, sum(t.work for t in tasks)) as bar:
            # Workers report sub-epochs through a manager queue so the bar moves during long
            # populations, not only when one finishes.
            queue = manager.Queue()
            listener = threading.Thread(target=_follow, args=(queue, bar), daemon=True)
            listener.start()
            parallel = Parallel(n_jobs=self.n_jobs, return_as="generator_unordered")
            for i, result in parallel(delayed(_indexed)(i, t.function, t.args, queue) for i, t in enumerate(tasks)):
                done(i, result)
            queue.put(None)
            listener.join()

    def future(self, key: str):
        raise KeyError(key)  # a finished batch's results are the caller's already

    def drain(self) -> None:
        pass


@dataclass
class Events:
    """A worker's progress channel: counts sent as events of the run's own topic (picklable, so it travels
    with the task)."""

    topic: str

    def put(self, count: int) -> None:
        from distributed import get_worker

        get_worker().log_event(self.topic, count)


@dataclass
class Dask:
    """A dask.distributed client: tasks are submitted at once and their results collected by `drain`."""

    client: Any
    retries: int = 2
    overlaps = True  # a batch may be submitted with the futures of one not yet drained
    topic: str = field(default_factory=lambda: f"countgrid-progress-{uuid.uuid4().hex}")
    _pending: dict = field(default_factory=dict)  # future -> (done callback, index)
    _futures: dict = field(default_factory=dict)  # task key -> future
    _stack: ExitStack | None = None
    _bar: tqdm | None = None
    _submitted: int = 0

    def submit(self, tasks: list[Task], done: Callable[[int, Any], None], label: str) -> None:
        if self._bar is None:
            self._stack = ExitStack()
            self._stack.enter_context(logging_redirect_tqdm())
            self._bar = self._stack.enter_context(_bar(label, 0))
            self.client.subscribe_topic(self.topic, lambda event: self._bar.update(event[1]))
        self._bar.total += sum(t.work for t in tasks)
        self._bar.set_description(label)  # one bar for every batch in flight: named after the last
        channel = Events(self.topic)
        for i, t in enumerate(tasks):
            # Tasks start in the order submitted (the runner's: stages first, largest first), as joblib hands
            # them out: left to itself the scheduler starts the ones submitted together in no such order.
            self._submitted += 1
            future = self.client.submit(t.function, *t.args, progress_queue=channel, key=t.key, pure=True,
                                        retries=self.retries, priority=-self._submitted)
            self._pending[future] = (done, i)
            self._futures[t.key] = future

    def future(self, key: str):
        """The future of a submitted task, for a task that needs its result."""
        return self._futures[key]

    def drain(self) -> None:
        """Hand every submitted task's result to its callback as it finishes."""
        from distributed import as_completed

        try:
            for future in as_completed(list(self._pending)):
                done, i = self._pending.pop(future)
                done(i, self._result(future))
        finally:
            if self._stack is not None:
                if self.client.status == "running":  # a client that lost its scheduler has closed itself
                    self.client.unsubscribe_topic(self.topic)
                self._stack.close()
                self._stack = self._bar = None
            self._futures.clear()

    def _result(self, future):
        from distributed.client import FutureCancelledError

        from countgrid.engines.compiled import CompileError

        try:
            return future.result()
        except CompileError as error:  # a worker without a compiler, as a local run says it
            raise InputError(f"config error: train.engine=compiled: on a dask worker: {error}") from None
        except (FutureCancelledError, OSError, TimeoutError) as error:
            why = getattr(error, "reason", None) or type(error).__name__  # e.g. scheduler-connection-lost
            raise ClusterError(f"the dask scheduler was lost ({why})") from None
        except Exception as error:
            if type(error).__name__ == "KilledWorker":  # the task took down every worker it was given
                raise ClusterError(f"dask: {error}") from None
            raise


# How the clusters this process starts are set up (docs/clusters.md#what-a-clusters-workers-need). A
# worker's nanny sets MALLOC_TRIM_THRESHOLD_=65536 by default, which fixes glibc's malloc thresholds: every
# large tensor of a population's pass is then mapped and unmapped afresh, and training ran 17 % slower than
# under joblib. Unset, malloc keeps its own adaptive thresholds, as in a local run. Each worker's event loop
# also samples its threads' stacks every 10 ms (the dashboard's profile) and every server checks its loop
# every 20 ms: on cores that every worker keeps busy these wake-ups took 4 % of a core in each worker and as
# much in this process, and `+study=1` on 2 workers ran 8 to 12 % slower than under joblib. No dashboard is started,
# a loop blocked for seconds shows as well at a check a second, and a task a worker holds one at a time
# (saturation 1.0, not 1.1's two, so that no task waits behind a busy worker while another is free) is
# never stolen: so no profile, a check a second and no work stealing. The memory monitor (every 100 ms)
# and the system monitor (every 500 ms) then still took 3.4 % of a core between the run's process and its
# two workers while idle, 1.4 to 1.6 % at a check of memory a second and of the system every 2 s: a population's
# memory grows over minutes, not in a second.
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                 "distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.worker.memory.monitor-interval": "1s",
                 "distributed.admin.system-monitor.interval": "2s"}
CLUSTER_CONFIG = {**WORKER_CONFIG, "distributed.scheduler.worker-saturation": 1.0,
                  "distributed.scheduler.work-stealing": False}


QUIET_HTTP = {"dashboard_address": "127.0.0.1:0"}  # a LocalCluster's scheduler_kwargs: see _cluster
# A SLURM cluster's scheduler runs on the submitting (login) node, which its users share: its HTTP server on
# any free port of every interface, so that a second user's run does not find 8787 taken (nor warn of it)
SLURM_HTTP = {"dashboard_address": ":0"}


def worker_config_file() -> str:
    """WORKER_CONFIG for workers started elsewhere (a SLURM job's, or `dask worker` by hand) as the text of a
    dask config file (YAML, in its JSON form) for a folder dask reads (~/.config/dask, or $DASK_CONFIG); not
    as DASK_* environment variables, which dask reads in lower case: MALLOC_TRIM_THRESHOLD_ stays set so."""
    nested: dict = {}
    for key, value in WORKER_CONFIG.items():
        *path, last = key.split(".")
        node = nested
        for part in path:
            node = node.setdefault(part, {})
        node[last] = value
    return json.dumps(nested)


def security(spec: dict, temporary: bool = False):
    """distributed's Security of parallel.security's files, one certificate for every role (this client, and
    the scheduler and workers of a cluster this run starts), encryption required; without them None (dask's
    own config decides), or with `temporary` credentials made for the run (Security.temporary())."""
    from distributed import Security

    files = {k: os.path.expanduser(v) for k, v in (spec.get("security") or {}).items() if v is not None}
    if files:
        cert, key = files["cert"], files.get("key")
        return Security(tls_ca_file=files["ca_file"], tls_client_cert=cert, tls_client_key=key,
                        tls_scheduler_cert=cert, tls_scheduler_key=key, tls_worker_cert=cert, tls_worker_key=key,
                        require_encryption=True)
    if not temporary:
        return None
    try:
        return Security.temporary()
    except ImportError:
        raise ClusterError("parallel.cluster=slurm makes TLS credentials for the run with the cryptography "
                           f"package, or takes parallel.security's files: {CLUSTER_EXTRA}") from None


def slurm_cluster(spec: dict):
    """SLURM jobs of single-threaded worker processes through dask-jobqueue (none submitted yet), over TLS:
    anyone who reaches a scheduler's port runs code as the user who started it."""
    try:
        from dask_jobqueue import SLURMCluster
    except ImportError:
        raise ClusterError(f"parallel.cluster=slurm needs dask-jobqueue: {CLUSTER_EXTRA}") from None
    s = spec["slurm"]
    return SLURMCluster(
        # temporary credentials: dask-jobqueue writes the workers' copy into shared_temp_directory (mode 0600)
        security=security(spec, temporary=True), protocol="tls://",
        shared_temp_directory=os.path.expanduser(s.get("shared_temp_directory") or os.getcwd()),
        queue=s["queue"], account=s["account"], cores=int(s["cores"]), processes=int(s["cores"]),
        memory=str(s["memory"]), walltime=str(s["walltime"]),
        # retire before the walltime ends a worker mid-task, not all at once (dask-jobqueue #122, #611)
        worker_extra_args=["--lifetime", str(s["lifetime"]), "--lifetime-stagger", str(s["lifetime_stagger"])],
        job_script_prologue=['export DASK_CONFIG="$(mktemp -d)"',
                             f"echo '{worker_config_file()}' > \"$DASK_CONFIG/countgrid.yaml\""],
        scheduler_options=SLURM_HTTP,
    )


def _client(spec: dict, n_jobs: int):
    """The client and, unless it joined a running scheduler, the cluster it started."""
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError(f"parallel=dask needs dask.distributed: {CLUSTER_EXTRA}") from None
    address, timeout = spec.get("address"), f"{float(spec.get('timeout') or 30)}s"
    cluster = None
    try:
        if address:
            return Client(str(address), timeout=timeout, security=_client_security(spec, str(address))), None
        with dask.config.set(CLUSTER_CONFIG):
            cluster = _cluster(spec, n_jobs, LocalCluster)
        return Client(cluster, timeout=timeout), cluster
    except (OSError, ValueError, TimeoutError) as error:
        if cluster is not None:
            cluster.close()
        where = f"parallel.address={address}" if address else "parallel=dask"
        if str(address).startswith("tls://") and _refused_by_tls(error):
            raise ClusterError(f"{where}: the TLS scheduler and this client did not accept each other's certificates "
                               f"({error}); parallel.security must name the CA that signed the scheduler's "
                               "certificate, and a certificate of this client's that it signed") from None
        raise ClusterError(f"{where}: no dask scheduler could be reached ({error}); start one with "
                           "`dask scheduler` and give its address, or set parallel.address=null for a "
                           "LocalCluster") from None


def _refused_by_tls(error: BaseException | None) -> bool:
    """A TLS handshake that failed, on either side, in the error or what caused it."""
    import ssl

    from distributed.comm.core import FatalCommClosedError

    while error is not None:
        if isinstance(error, (ssl.SSLError, FatalCommClosedError)):
            return True
        error = error.__cause__ or error.__context__
    return False


def _client_security(spec: dict, address: str):
    """parallel.security's, or dask's own config's: for a tls:// address one of them must give a certificate."""
    from distributed import Security

    given = security(spec)
    if address.startswith("tls://") and (given or Security()).get_connection_args("client")["ssl_context"] is None:
        raise ClusterError(f"parallel.address={address}: a TLS scheduler admits only clients with a certificate its "
                           "CA signed; give parallel.security.ca_file, .cert and .key (docs/clusters.md)")
    return given


def _cluster(spec: dict, n_jobs: int, LocalCluster):
    """The cluster this process starts: SLURM jobs, or worker processes on this machine."""
    if spec.get("cluster") == "slurm":
        cluster, bounds = slurm_cluster(spec), spec["slurm"]
        # jobs started as the work needs them, within the bounds
        cluster.adapt(minimum_jobs=int(bounds["minimum_jobs"]), maximum_jobs=int(bounds["maximum_jobs"]))
        return cluster
    # on this machine only; no dashboard (it needs bokeh, which the extra does not bring); the scheduler's
    # HTTP server (health, metrics) comes without it, on 8787 unless told otherwise: any free port, so that
    # two runs on one machine do not warn of the port
    # its workers' records into the run's log (cluster_logs.LogFile), none on this process's terminal; over TLS
    # with parallel.security's files (127.0.0.1 is open to the machine's other users)
    tls = security(spec)
    return LocalCluster(n_workers=n_jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, scheduler_kwargs=QUIET_HTTP, silence_logs=logging.CRITICAL + 1,
                        security=tls, protocol="tls://" if tls else None)


def _trim_threshold() -> str | None:
    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def _warn_of_trimming(client) -> None:
    """Workers started elsewhere with dask's default malloc settings train slower: say how to start them."""
    trimming = [w for w, value in client.run(_trim_threshold).items() if value is not None]
    if trimming:
        log.warning("dask: %d of the workers run with MALLOC_TRIM_THRESHOLD_ set (dask's default), which slows "
                    "training by about 15 %%; start them with this dask config in ~/.config/dask/countgrid.yaml: "
                    "%s (docs/clusters.md)", len(trimming), worker_config_file())


@contextmanager
def connect(spec: dict, n_jobs: int):
    """The backend `spec` (the config's `parallel` node as a dict) names, open for the block."""
    if spec.get("backend", "local") == "local":
        yield Local(n_jobs)
        return
    try:  # distributed's import sets its loggers up: the routing of cluster_logs comes after it
        from countgrid.runs import cluster_logs
    except ImportError:
        raise ClusterError(f"parallel=dask needs dask.distributed: {CLUSTER_EXTRA}") from None
    with cluster_logs.into_log_file():
        client, cluster = _client(spec, n_jobs)
        try:
            client.forward_logging("countgrid", level=logging.INFO)
            client.subscribe_topic("all", cluster_logs.report_lost_workers)
            if cluster is not None and not spec.get("cluster") and (plugin := cluster_logs.worker_log_file()):
                client.register_plugin(plugin)
            log.info("dask: scheduler %s", client.scheduler.address)
            if cluster is None:
                _warn_of_trimming(client)
            yield Dask(client, retries=int(spec.get("retries", 2)))
        finally:
            if client.status == "running":  # (a client that lost its scheduler closes itself)
                client.unsubscribe_topic("all")  # before the scheduler tells this client of its own leaving
            client.close()
            if cluster is not None:
                cluster.close()
