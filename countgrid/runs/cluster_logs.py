"""The cluster's own log records kept off the terminal (parallel=dask; docs/clusters.md#what-the-terminal-shows).

A run under `parallel=dask` shows on its terminal what a local run shows: countgrid's lines, the progress
bar, the warnings that concern the user. What distributed says of its own machinery (a dozen INFO lines as a
cluster starts and stops, the tracebacks of a connection closed under it as a worker or the scheduler is
lost) goes to the run's log file (Hydra's job log, `countgrid.log`) only, through Python logging's own
handlers and propagation: the loggers of the cluster's machinery hand their records to the file handlers of
the root logger, and do not pass them on to its terminal handlers. A worker lost mid-run is one countgrid
line, from the scheduler's own `remove-worker` event. The worker processes of a LocalCluster (children of
this process, on its terminal) write their records to the same file (`LogFile`, a worker plugin) instead of
their stderr (LocalCluster's `silence_logs`).

Imported by countgrid.runs.parallel only once a run asks for dask.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager

from distributed import WorkerPlugin

log = logging.getLogger("countgrid.runs.parallel")

# distributed's loggers, and those of the event loop it runs (tornado's "Exception in callback", asyncio's
# "Task exception was never retrieved" are tracebacks of distributed's coroutines; countgrid uses neither)
CLUSTER_LOGGERS = ("distributed", "tornado", "asyncio")




class _Into(logging.Handler):
    """Hands each record to the given handlers (the run's log files). Not a StreamHandler, so that
    distributed's `silence_logs`, which sets the level of the StreamHandlers on its logger, leaves the
    run's log file (a FileHandler) as it is."""

    def __init__(self, handlers: list[logging.Handler]):
        super().__init__()
        self.targets = handlers

    def emit(self, record: logging.LogRecord) -> None:
        for handler in self.targets:
            if record.levelno >= handler.level:
                handler.handle(record)


def log_files() -> list[logging.FileHandler]:
    """The root logger's file handlers: under Hydra its job log (`<run dir>/countgrid.log`)."""
    return [h for h in logging.getLogger().handlers if isinstance(h, logging.FileHandler)]


@contextmanager
def into_log_file():
    """For the block, the cluster's records reach the run's log file only (or nowhere, without one)."""
    names = [n for n in list(logging.Logger.manager.loggerDict) if n.split(".")[0] in CLUSTER_LOGGERS]
    loggers = [logging.getLogger(n) for n in {*names, *CLUSTER_LOGGERS}]
    saved = [(lg, lg.handlers[:], lg.propagate, lg.level) for lg in loggers]
    files = log_files()
    try:
        for lg in loggers:  # each record up to its family's top logger (distributed gives some their own)
            lg.handlers, lg.propagate = [], True
        for name in CLUSTER_LOGGERS:
            top = logging.getLogger(name)
            top.handlers, top.propagate = [_Into(files)], False
        logging.getLogger("distributed").setLevel(logging.INFO)  # distributed's own default: the log tells all
        yield
    finally:
        for lg, handlers, propagate, level in saved:
            lg.handlers, lg.propagate = handlers, propagate
            lg.setLevel(level)


class LogFile(WorkerPlugin):
    """A worker plugin: the worker process's cluster records into the
    run's log file, beside the run's own. For workers on this machine only (a LocalCluster's)."""

    name = "countgrid-log-file"

    def __init__(self, path: str, fmt: str | None):
        self.path, self.fmt, self.handler = path, fmt, None

    def setup(self, worker) -> None:
        self.handler = logging.FileHandler(self.path, mode="a", delay=True)
        self.handler.setFormatter(logging.Formatter(self.fmt))
        for name in CLUSTER_LOGGERS:
            logging.getLogger(name).addHandler(self.handler)

    def teardown(self, worker) -> None:
        # its own handler alone: a file handler of the worker's own (or of another plugin) stays
        if self.handler is None:
            return
        for name in CLUSTER_LOGGERS:
            logging.getLogger(name).removeHandler(self.handler)
        self.handler.close()
        self.handler = None


def worker_log_file() -> LogFile | None:
    """The plugin for the run's log file, if the run has one."""
    files = log_files()
    if not files:
        return None
    fmt = files[0].formatter._fmt if files[0].formatter is not None else None
    return LogFile(files[0].baseFilename, fmt)


def report_lost_workers(event) -> None:
    """A handler of the scheduler's "all" topic: a worker that left unasked is one line."""
    _, message = event
    if not isinstance(message, dict) or message.get("action") != "remove-worker" or message.get("expected"):
        return
    n = len([k for k in message.get("processing-tasks", ()) if str(k).startswith("population-")])
    again = {0: "", 1: "; the population it was training runs again on another worker"}.get(
        n, f"; the {n} populations it was training run again on other workers")
    log.warning("dask: lost the worker %s%s", message.get("worker", "?"), again)
