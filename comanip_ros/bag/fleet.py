"""Many bags at once (``comanip analyze BAG [BAG ...]``, a folder of bags, a glob): a fleet.

Each bag is analysed exactly as alone (:func:`analyse_one`, the single-bag command's work: the same
:func:`~comanip_ros.bag.analysis.analyze` with the bag's
:class:`~comanip_ros.bag.options.AnalysisOptions`, then ``summary.txt``) into its own folder under the
output folder, named by its path relative to the bags' common parent. Then the fleet's summary
(:func:`write_fleet`): one row per bag (``fleet.csv`` or ``fleet.parquet``), a figure ranking the
bags (``fleet.png``), the worst moments across the fleet (``worst.csv`` / ``.parquet``: bag, time,
stamp, value) and the text printed (``fleet.txt``), made from each bag's row and worst moments
(fleet_records.py).

Where the bags run (:class:`Executor`, :func:`run_fleet`):

- ``local``, one process: one bag after the other, here;
- ``local`` with N processes (``--jobs N``): N bags at a time, each in a worker process of a
  ``concurrent.futures`` pool (no engine): the local, engine-free way;
- ``local-dask[:N]``: a ``dask.distributed`` LocalCluster of N worker processes started here;
- ``dask://HOST:PORT``: the scheduler of an existing ``dask.distributed`` cluster. Each bag is a task;
  its worker reads the bag from its path (the worker must see it: a shared file system) and writes
  the bag's outputs there; this process (the client) gathers the outcomes and writes the fleet's
  summary.

A bag that fails (corrupt, a missing topic, a bad model, an output place) and a bag whose worker
dies are outcomes too, reported with their reason; the other bags go on.
"""

from __future__ import annotations

import concurrent.futures
import fnmatch
import glob
import logging
import multiprocessing
import os
import signal
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

from ..exceptions import BagError, ComanipError, ExecutorError, OutputError
from ..pipeline import PipelineConfig
from .analysis import AnalysisSummary, OutputFolder, analyze, check_new_bag, output_folder
from .extras import require
from .fleet_records import (
    BAG_OUTPUTS,
    WORST_COLUMNS,
    BagOutcome,
    FleetReport,
    fleet_columns,
    fleet_output_files,
    format_fleet,
    remove_stale,
    summary_row,
    worst_moments,
    write_fleet,
)
from .options import DEFAULTS, AnalysisOptions
from .tables import record_columns, write_records
from .workers import end_pool_now

LOG = logging.getLogger(__name__)

#: What a bag is: a folder with rosbag2's metadata.yaml, or a single storage file rosbags opens.
BAG_FILE_SUFFIXES = (".mcap", ".db3")
#: How long the client waits for an existing scheduler to answer.
CONNECT_TIMEOUT = 10.0  # s
#: How long the client waits for an existing scheduler to have a worker before it gives up.
WORKER_WAIT = 60.0  # s


# ------------------------------------------------------------------------------------ the bags
@dataclass(frozen=True)
class FleetBag:
    """A bag of the fleet: its path and its label (its output folder, relative to ``--out``)."""

    path: Path
    label: str


def is_bag(path: Path) -> bool:
    """A rosbag2 folder (with metadata.yaml) or a storage file rosbags opens on its own.
    :raises BagError: a folder that cannot be read."""
    path = Path(path)
    try:
        if path.is_dir():
            return (path / "metadata.yaml").is_file()
        return path.is_file() and path.suffix in BAG_FILE_SUFFIXES
    except OSError as exc:
        raise _unreadable(path, exc) from exc


def _exists(path: Path) -> bool:
    """``path.exists()``, but a path under a folder that cannot be read is a :class:`BagError`."""
    try:
        return path.exists()
    except OSError as exc:
        raise _unreadable(path, exc) from exc


def _unreadable(path, exc: OSError, consequence: str = "") -> BagError:
    """The error of a path the walk or a test cannot read (``consequence``: what it means, appended)."""
    return BagError(f"cannot read '{path}': {exc.strerror or exc}{consequence}")


def _at_or_above(target: str, real: str) -> bool:
    """The real folder ``target`` is ``real`` or a folder above it."""
    return real == target or real.startswith(target.rstrip(os.sep) + os.sep)


def _no_empty_path(inputs: Sequence[str]) -> None:
    """:raises BagError: an empty argument (an unset shell variable), which is not "the current folder"."""
    for text in inputs:
        if not text.strip():
            raise BagError(f"an empty bag path ({text!r})")


def _bags_in(folder: Path) -> list:
    """The bags under ``folder``, in path order; a bag folder's own files are not bags of their own.
    Linked folders are followed (each real folder once: a link cycle ends).
    :raises BagError: a folder below that cannot be read (its bags would be left out unseen)."""
    found, seen = [], set()

    def unreadable(exc: OSError) -> None:
        raise _unreadable(exc.filename, exc, " (its bags would be left out)")

    for root, dirs, files in os.walk(folder, onerror=unreadable, followlinks=True):
        real = os.path.realpath(root)
        if real in seen:
            dirs[:] = []
            continue
        seen.add(real)
        if "metadata.yaml" in files:
            found.append(Path(root))
            dirs[:] = []
            continue
        # Real folders before links (a bag keeps its own path as label); no link up to a folder
        # this one is in (a loop, or out of the folder given: '..', '/').
        kept = []
        for d in dirs:
            path = os.path.join(root, d)
            link = os.path.islink(path)
            if not (link and _at_or_above(os.path.realpath(path), real)):
                kept.append((link, d))
        dirs[:] = [d for _, d in sorted(kept)]
        found.extend(Path(root) / f for f in sorted(files) if Path(f).suffix in BAG_FILE_SUFFIXES)
    return sorted(found)


def single_bag(inputs: Sequence[str]) -> bool:
    """The command's inputs are one bag, analysed as ever (today's layout): one argument that is a
    bag, or that does not exist (the analysis says so), and not a pattern nor a folder of bags.
    :raises BagError: an empty argument."""
    _no_empty_path(inputs)
    if len(inputs) != 1:
        return False
    path = Path(inputs[0])
    if _exists(path):
        return is_bag(path) or not path.is_dir()
    return not glob.has_magic(inputs[0])


def find_bags(inputs: Sequence[str], must_exist: bool = True) -> list:
    """The fleet's bags from the command's inputs: bags, folders holding bags (searched below, in
    path order), glob patterns (``**`` too). Each bag once, by its absolute path (a worker's working
    folder is not this one's); labels are the paths relative to the bags' common parent.
    ``must_exist`` False (a Dask cluster, whose workers may see paths this machine does not): a path
    that is not here is taken as a bag all the same.
    :raises BagError: an input that holds or matches no bag, a missing path."""
    bags: list = []
    _no_empty_path(inputs)
    for text in inputs:
        path = Path(text)
        if _exists(path):
            found = [path] if is_bag(path) or not path.is_dir() else _bags_in(path)
            if not found:
                raise BagError(f"no bag found in '{path}' (a bag is a folder with metadata.yaml, or an .mcap or "
                               f".db3 file)")
        elif glob.has_magic(text):
            found = []
            for name in sorted(glob.glob(text, recursive=True)):
                match = Path(name)
                found.extend([match] if is_bag(match) else (_bags_in(match) if match.is_dir() else []))
            if not found:
                raise BagError(f"no bag matches '{text}'")
        elif must_exist:
            raise BagError(f"no bag at '{path}'")
        else:
            found = [path]
        bags.extend(found)
    # Each bag once, also when a link and its target (or two links) name it.
    first: dict = {}
    for b in bags:
        first.setdefault(os.path.realpath(b), Path(os.path.abspath(b)))
    unique = list(first.values())
    if not unique:
        raise BagError("no bag given")
    parents = [b.parent for b in unique]
    base = Path(os.path.commonpath([str(p) for p in parents])) if len(parents) > 1 else parents[0]
    return [FleetBag(path=b, label=b.relative_to(base).as_posix()) for b in unique]


# ------------------------------------------------------------------------------------ configs
@dataclass(frozen=True)
class ConfigChoice:
    """``--config FILE`` (every bag) or ``--config GLOB=FILE`` (the bags whose label or name match)."""

    pattern: str  # '' for the default
    path: str

    @classmethod
    def parse(cls, text: str) -> "ConfigChoice":
        """A plain file, unless the text holds '=' and is not an existing file (a file name may hold one)."""
        if "=" in text and not Path(text).exists():
            pattern, path = text.split("=", 1)
            if not pattern or not path:
                raise BagError(f"--config '{text}': expected FILE or GLOB=FILE")
            return cls(pattern, path)
        return cls("", text)

    def matches(self, bag: FleetBag) -> bool:
        return not self.pattern or fnmatch.fnmatch(bag.label, self.pattern) or \
            fnmatch.fnmatch(bag.path.name, self.pattern)


def choose_configs(choices: Sequence[str], bags: Sequence[FleetBag]) -> dict:
    """label -> parameter file: the first ``GLOB=FILE`` whose glob matches the bag, else the plain
    FILE. :raises BagError: a bag that none fits."""
    parsed = [ConfigChoice.parse(c) for c in choices]
    patterns = [c for c in parsed if c.pattern]
    defaults = [c for c in parsed if not c.pattern]
    if len(defaults) > 1:
        raise BagError(f"--config: several plain files ({', '.join(c.path for c in defaults)}); give the others as "
                       f"GLOB=FILE (the bags they are for)")
    chosen = {}
    for bag in bags:
        choice = next((c for c in patterns if c.matches(bag)), defaults[0] if defaults else None)
        if choice is None:
            raise BagError(f"no --config for bag '{bag.label}': none of "
                           f"{', '.join(repr(c.pattern) for c in patterns)} matches it, and no plain --config FILE")
        chosen[bag.label] = choice.path
    for c in patterns:  # a typo in a glob would quietly give its bags the default file
        if not any(c.matches(bag) for bag in bags):
            LOG.warning("--config '%s=%s': the glob matches none of the %d bag(s)", c.pattern, c.path, len(bags))
    return chosen


def load_configs(files: Sequence[str]) -> dict:
    """file -> PipelineConfig, each file read once. :raises ParameterError: one naming the file."""
    from ..pipeline import load_parameter_file

    return {f: PipelineConfig.from_parameters(load_parameter_file(f)) for f in dict.fromkeys(files)}


# ------------------------------------------------------------------------------------ one bag
def one_bag_files(options: AnalysisOptions) -> list[str]:
    """The files the single-bag command writes into its output folder: ``summary.txt``, the analysis'
    (:meth:`AnalysisOptions.files`) and, with ``table_format`` parquet, ``summary.parquet``."""
    return ["summary.txt"] + options.files() + (["summary.parquet"] if options.table_format == "parquet" else [])


def analyse_one(bag: Path, config: PipelineConfig, out: Union[Path, OutputFolder],
                options: AnalysisOptions = DEFAULTS, *, label: str = "",
                config_file: str = "") -> AnalysisSummary:
    """The single-bag command's work: every output place checked (``out`` a folder, or one prepared
    already: :func:`~comanip_ros.bag.analysis.output_folder` of :func:`one_bag_files`), :func:`analyze`
    into it, ``summary.txt`` (with ``table_format`` parquet also ``summary.parquet``, the bag's
    summary row). The fleet runs exactly this for each bag. :raises ComanipError: as analyze_bag."""
    if options.table_format == "parquet":
        from .tables import require_pyarrow

        require_pyarrow()
    # every output place before the analysis, the folder once
    folder = out.require(one_bag_files(options)) if isinstance(out, OutputFolder) else \
        output_folder(Path(out), one_bag_files(options))
    if options.write_bag is not None:
        check_new_bag(options.write_bag)
    remove_stale(folder.path, (), BAG_OUTPUTS)  # before: a bag that fails now leaves no earlier outputs
    summary = analyze(Path(bag), config, folder, options)
    path = folder.path / "summary.txt"
    try:
        path.write_text(summary.format() + "\n")
        if options.table_format == "parquet":
            row = summary_row(label or Path(bag).name, summary, config_file, str(folder.path))
            path = folder.path / "summary.parquet"
            write_records(path, [row], record_columns([row], fleet_columns([row])), "parquet")
    except OSError as exc:
        raise OutputError(f"cannot write '{path}': {exc.strerror or exc}") from exc
    return summary


# ------------------------------------------------------------------------------------ a bag as a task
@dataclass(frozen=True)
class BagJob:
    """What a worker needs to analyse one bag: plain, picklable values (its config already read)."""

    bag: str
    label: str
    out_dir: str
    config: PipelineConfig
    config_file: str = ""
    options: AnalysisOptions = DEFAULTS  # the bag's analysis (no output bag: one bag, not a fleet)
    worst: int = 20


def failed_outcome(job: BagJob, reason: str, seconds: float = 0.0, worker: str = "") -> BagOutcome:
    """The outcome of ``job``'s bag that failed, with the ``reason``."""
    return BagOutcome.failed(job.label, job.bag, reason, seconds=seconds, worker=worker, config_file=job.config_file,
                             outputs=job.out_dir)


# One analysis at a time in a process: it is GIL-bound (threads would not run two faster), and
# pyplot's state and gc.freeze are the process's (a Dask worker may run several tasks in threads).
_ONE_AT_A_TIME = threading.Lock()


def run_bag(job: BagJob) -> BagOutcome:
    """Analyse one bag (:func:`analyse_one` into ``job.out_dir``); a bag that fails is an outcome
    with its reason, not an exception. Runs in this process, a pool worker or a Dask worker."""
    worker = f"{socket.gethostname()}:{os.getpid()}"
    start = time.perf_counter()
    with _ONE_AT_A_TIME:
        try:
            summary = analyse_one(Path(job.bag), job.config, Path(job.out_dir), job.options, label=job.label,
                                  config_file=job.config_file)
        except ComanipError as exc:
            return failed_outcome(job, str(exc), time.perf_counter() - start, worker)
        except ModuleNotFoundError as exc:  # a worker without the bag tools' packages
            return failed_outcome(job, f"the worker lacks the Python package '{exc.name}': python3 -m pip install "
                                          f"'comanip_ros[bag]' there", time.perf_counter() - start, worker)
        except MemoryError:
            return failed_outcome(job, "out of memory", time.perf_counter() - start, worker)
        except Exception as exc:  # noqa: BLE001 - any other failure of this bag is its outcome
            LOG.debug("bag %s failed", job.bag, exc_info=True)
            return failed_outcome(job, f"unexpected error: {type(exc).__name__}: {exc}",
                                     time.perf_counter() - start, worker)
        seconds = time.perf_counter() - start
        row = summary_row(job.label, summary, job.config_file, job.out_dir)
        worst = worst_moments(job.label, summary, job.worst)
        row.update(seconds=seconds, worker=worker)
        summary.rows = None  # the samples stay here: only the row and the moments travel
        return BagOutcome(job.label, job.bag, True, "", row, worst, seconds, worker)


# ------------------------------------------------------------------------------------ executors
@dataclass(frozen=True)
class Executor:
    """Where the bags run: ``local`` (here, or ``processes`` at a time in a pool), ``local-dask``
    (a LocalCluster of ``workers``, 0: one per core) or ``dask`` (the scheduler at ``address``)."""

    kind: str = "local"
    address: str = ""  # tcp://HOST:PORT
    workers: int = 0

    @classmethod
    def parse(cls, text: str) -> "Executor":
        """``local``, ``local-dask``, ``local-dask:N`` or ``dask://HOST:PORT``. :raises ValueError:."""
        if text == "local":
            return cls()
        if text == "local-dask" or text.startswith("local-dask:"):
            count = text.partition(":")[2]
            if not count:
                return cls("local-dask")
            if not count.isdigit() or not 1 <= int(count) <= 256:
                raise ValueError(f"local-dask:N takes 1 to 256 worker processes, got {count!r}")
            return cls("local-dask", workers=int(count))
        if text.startswith("dask://"):
            host, port = _host_port(text[len("dask://"):])
            return cls("dask", address=f"tcp://{host}:{port}" if ":" not in host else f"tcp://[{host}]:{port}")
        raise ValueError(f"expected local, local-dask[:N] or dask://HOST:PORT, got {text!r}")

    @property
    def host_port(self) -> tuple:
        return _host_port(self.address[len("tcp://"):])

    def describe(self) -> str:
        if self.kind == "local-dask":
            return f"a Dask LocalCluster of {self.workers or 'one per core'} workers"
        return f"the Dask scheduler at {self.address}" if self.kind == "dask" else "this machine"


def _host_port(text: str) -> tuple:
    if text.startswith("["):  # [IPv6]:PORT
        host, _, rest = text[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ""
    else:
        host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535 or "/" in host:
        raise ValueError(f"expected dask://HOST:PORT (a port 1 to 65535), got 'dask://{text}'")
    return host, int(port)


def require_dask():
    """dask.distributed; :raises MissingExtraError: naming the ``dask`` extra."""
    distributed = require("distributed", "dask", "--executor")
    # Its loggers say INFO about every connection: the command's own level (--verbose: DEBUG) rules.
    if not logging.getLogger().isEnabledFor(logging.INFO):
        logging.getLogger("distributed").setLevel(logging.WARNING)
    return distributed


def run_fleet(jobs: Sequence[BagJob], executor: Executor = Executor(), processes: int = 1,
              on_outcome: Optional[Callable[[BagOutcome], None]] = None,
              task: Callable[[BagJob], BagOutcome] = run_bag) -> list:
    """Run ``task`` (:func:`run_bag`) for every job on ``executor`` (``processes``: a local pool's
    size); the outcomes in the jobs' order, each also given to ``on_outcome`` as it comes.
    :raises ExecutorError: a cluster that cannot be reached or started, :raises MissingExtraError:."""
    jobs = list(jobs)
    report = on_outcome or (lambda outcome: None)
    if executor.kind in ("local-dask", "dask"):
        return _run_dask(jobs, executor, report, task)
    if processes > 1 and len(jobs) > 1:
        return _run_pool(jobs, min(processes, len(jobs)), report, task)
    outcomes = []
    for job in jobs:
        outcomes.append(task(job))
        report(outcomes[-1])
    return outcomes


# --- the local pool: engine-free. A worker process that dies breaks a concurrent.futures pool (every
# bag in it fails with BrokenProcessPool): the bags it had not started are given to a new pool, and
# those it had started are tried again each alone, so that only the bag that kills its worker fails.
_STARTED: list = []  # a pool worker's queue of started job indices


def _pool_init(started) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the group: the parent ends the pool
    _STARTED[:] = [started]
    parent = os.getppid()

    def watch() -> None:  # a worker must not outlive the command (killed, say) holding its pipes
        while os.getppid() == parent:
            time.sleep(0.25)
        os._exit(1)

    threading.Thread(target=watch, name="comanip-parent-watch", daemon=True).start()


def _pool_task(task: Callable, job: BagJob, index: int) -> BagOutcome:
    _STARTED[0].put(index)  # a SimpleQueue: written at once, before the analysis
    return task(job)


def _pool_round(jobs: list, todo: list, processes: int, started, outcomes: dict, report, task) -> tuple:
    """Run the jobs ``todo`` in a new pool; (not started, started but unfinished) when it broke."""
    context = multiprocessing.get_context("spawn")  # no fork of Pinocchio state (as workers.py)
    pool = concurrent.futures.ProcessPoolExecutor(processes, mp_context=context, initializer=_pool_init,
                                                  initargs=(started,))
    try:
        futures = {pool.submit(_pool_task, task, jobs[i], i): i for i in todo}
        for future in concurrent.futures.as_completed(futures):
            i = futures[future]
            try:
                outcomes[i] = future.result()
            except concurrent.futures.process.BrokenProcessPool:
                continue  # sorted out below
            except Exception as exc:  # noqa: BLE001 - the task's own failure (run_bag returns them)
                outcomes[i] = failed_outcome(jobs[i], f"{type(exc).__name__}: {exc}")
            report(outcomes[i])
    except BaseException:  # Ctrl-C, SIGTERM: the workers are ended at once
        end_pool_now(pool)
        raise
    pool.shutdown(wait=True)
    begun = set()
    while not started.empty():
        begun.add(started.get())
    unfinished = [i for i in todo if i not in outcomes]
    return [i for i in unfinished if i not in begun], [i for i in unfinished if i in begun]


def _run_pool(jobs: list, processes: int, report, task) -> list:
    started = multiprocessing.get_context("spawn").SimpleQueue()
    outcomes: dict = {}
    todo, suspects = list(range(len(jobs))), []
    while todo:
        todo, broke = _pool_round(jobs, todo, processes, started, outcomes, report, task)
        suspects += broke
    for i in suspects:  # each alone: if it breaks its pool again, it is the one
        _pool_round(jobs, [i], 1, started, outcomes, report, task)
        if i not in outcomes:
            outcomes[i] = failed_outcome(jobs[i], "its worker process died while analysing it (killed, out of "
                                                     "memory or a crash), also when analysed alone")
            report(outcomes[i])
    return [outcomes[i] for i in range(len(jobs))]


# --- Dask
def _check_reachable(executor: Executor) -> None:
    """A scheduler that refuses the connection fails at once (dask's own client retries until its
    timeout). :raises ExecutorError:."""
    host, port = executor.host_port
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        raise ExecutorError(f"cannot reach the Dask scheduler at {executor.address}: "
                            f"{exc.strerror or exc}") from exc


def check_executor(executor: Executor) -> None:
    """Before any work: the Dask extra is there and an existing scheduler answers.
    :raises MissingExtraError:, :raises ExecutorError:."""
    if executor.kind == "local":
        return
    require_dask()
    if executor.kind == "dask":
        _check_reachable(executor)


def _start_client(executor: Executor):
    """(client, cluster or None) for ``executor``. :raises ExecutorError:."""
    distributed = require_dask()
    if executor.kind == "local-dask":
        workers = executor.workers or os.cpu_count() or 1
        try:
            # Its HTTP server (health, metrics) on a free port of the loopback: another cluster may have
            # 8787; no dashboard (it needs bokeh).
            # A bag whose worker dies is tried once more (on a new worker), then reported.
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                               host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0",
                                                                 "allowed_failures": 1})
        except Exception as exc:  # noqa: BLE001 - distributed raises several kinds
            raise ExecutorError(f"cannot start a Dask LocalCluster of {workers} workers: "
                                f"{type(exc).__name__}: {exc}") from exc
        try:
            return distributed.Client(cluster, set_as_default=False), cluster
        except BaseException:
            cluster.close()
            raise
    _check_reachable(executor)
    try:
        client = distributed.Client(executor.address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, a comm error ...
        raise ExecutorError(f"cannot connect to the Dask scheduler at {executor.address}: "
                            f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}") from exc
    return client, None


def _wait_for_a_worker(client, executor: Executor) -> None:
    """After the bags are submitted (an adaptive cluster starts workers for pending tasks): a scheduler
    that still has no worker after :data:`WORKER_WAIT` would hold them for ever. :raises ExecutorError:."""
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT)
    except Exception as exc:  # noqa: BLE001 - TimeoutError, or the scheduler went away
        raise ExecutorError(f"the Dask scheduler at {executor.address} has no worker (waited {WORKER_WAIT:g} s): "
                            f"start one with 'dask worker {executor.address}'") from exc


def _engine_reason(exc: BaseException) -> str:
    """Why a task failed on the cluster (not a bag's own failure, which run_bag returns)."""
    name = type(exc).__name__
    text = " ".join(str(exc).split())
    if name == "KilledWorker":  # the scheduler gave up after distributed.scheduler.allowed-failures deaths
        return f"its Dask worker died while analysing it (KilledWorker: {text.split('. ')[0][:300]})"
    if isinstance(exc, ModuleNotFoundError):
        return f"the Dask worker cannot run it: no module '{exc.name}' there (install comanip_ros on the workers)"
    return f"the Dask task failed: {name}: {text[:300]}"


def _run_dask(jobs: list, executor: Executor, report, task) -> list:
    distributed = require_dask()
    client, cluster = _start_client(executor)
    run = uuid.uuid4().hex[:8]  # keys of this run: another client's fleet on the same cluster is apart
    futures: dict = {}
    try:
        for i, job in enumerate(jobs):
            futures[client.submit(task, job, key=f"comanip-{run}-{i}", pure=False)] = i
        if cluster is None:
            _wait_for_a_worker(client, executor)
        outcomes: dict = {}
        for future in distributed.as_completed(list(futures), loop=client.loop):
            i = futures[future]
            if future.status == "finished":
                try:
                    outcomes[i] = future.result()
                except Exception as exc:  # noqa: BLE001 - a result that cannot come back
                    outcomes[i] = failed_outcome(jobs[i], _engine_reason(exc))
            else:
                try:
                    error = future.exception()
                except Exception as cancelled:  # noqa: BLE001 - cancelled (the scheduler went away)
                    error = cancelled
                outcomes[i] = failed_outcome(jobs[i], _engine_reason(error))
            report(outcomes[i])
        return [outcomes[i] for i in range(len(jobs))]
    finally:  # also on Ctrl-C and SIGTERM: the cluster is not left working for nobody
        unfinished = [f for f in futures if not f.done()]
        try:
            if unfinished:
                client.cancel(unfinished)
        except Exception:  # noqa: BLE001 - a scheduler already gone
            pass
        try:
            client.close()
        except Exception:  # noqa: BLE001 - a scheduler already gone
            pass
        if cluster is not None:
            cluster.close()


__all__ = ["AnalysisOptions", "BagJob", "BagOutcome", "ConfigChoice", "Executor", "ExecutorError", "FleetBag",
           "FleetReport", "analyse_one", "check_executor", "choose_configs", "failed_outcome", "find_bags",
           "fleet_columns", "fleet_output_files", "format_fleet", "is_bag", "load_configs", "one_bag_files",
           "remove_stale", "require_dask", "run_bag", "run_fleet", "single_bag", "summary_row", "worst_moments",
           "write_fleet", "WORST_COLUMNS"]
