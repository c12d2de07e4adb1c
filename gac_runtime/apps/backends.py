"""Where a study's jobs run: a local pool of processes, or a Ray cluster (`--backend ray [--address A]`).

``run_jobs(fn, jobs, workers, backend=…)`` calls ``fn(job)`` once per job and returns the results in completion
order, with a progress bar; at most ``workers`` jobs run at once on either backend, so a shared cluster is not
flooded. On Ray (the ``[ray]`` extra) a job's local files — the keys named in ``files``: a checkpoint, a runtime
config, a task file — travel through Ray's object store (read once, sent once) and are written into a cache folder
of the node that runs the job, keyed by their SHA-256, so nodes without the driver's file system run the same job.
Every node needs gac_runtime installed (the same version); `ray start` from the project's virtualenv does that.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import multiprocessing as mp
import os
import queue
import signal
import tempfile
import threading
from collections.abc import Callable, Iterable
from pathlib import Path

from gac_runtime.common.errors import UsageError
from gac_runtime.common.log import get_logger

log = get_logger(__name__)

BACKENDS = ("local", "ray")


def check_backend(backend: str, address: str | None) -> None:
    """A wrong backend or an address without Ray: one line naming what is accepted."""
    if backend not in BACKENDS:
        raise UsageError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise UsageError("--address: only with --backend ray (the Ray cluster's head, e.g. 10.0.0.5:6379)")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise UsageError("--backend ray needs the [ray] extra: pip install 'gac_runtime[ray]'")


def run_jobs(fn: Callable[[dict], object], jobs: list[dict], workers: int, *, backend: str = "local",
             address: str | None = None, progress: bool = True, desc: str = "", files: Iterable[str] = (),
             init: Callable[[], None] | None = None) -> list:
    """``init``: called once in each local worker before its first job (e.g. what every job would load); Ray's
    workers go without it (a job must not need it)."""
    check_backend(backend, address)
    if backend == "ray":
        return _run_ray(fn, jobs, workers, address, progress, desc, tuple(files))
    return _run_local(fn, jobs, workers, progress, desc, init)


def _bar(total: int, desc: str, progress: bool):
    from gac_runtime.common.progress import progress as bar

    return bar(total=total, desc=desc, unit="job", enabled=progress)


def _pool_context():
    """Workers forked from a fork server that preloaded what they run (apps/pool_preload.py): a clean process of its
    own, started once per driver, so no socket or thread of the driver's is inherited, as with spawned interpreters,
    without each worker importing and loading everything again. Spawn where there is no fork server."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["gac_runtime.apps.pool_preload"])
    return ctx


@contextlib.contextmanager
def _ctrl_c_ignored():
    """SIGINT ignored in this process for the block (processes started in it are born ignoring it), where signal
    handlers can be set (the main thread)."""
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def _ready() -> None:
    """A child that does nothing: its start returns once the fork server has preloaded (its first pool: a wait)."""


def _local_worker(fn, tasks, results, init, environ: dict) -> None:
    """One local worker: jobs from ``tasks`` until None, each result (or the job's exception) into ``results``.

    ``environ``: the driver's environment when the pool started, put in place first (multiprocessing hands a forked
    worker the driver's folder and module path, not its environment: it would have the long-lived fork server's).
    Ctrl-C is the driver's (it kills the workers): a worker's own KeyboardInterrupt would only wedge the queues."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.clear()
    os.environ.update(environ)
    if init is not None:
        init()
    while (item := tasks.get()) is not None:
        i, job = item
        try:
            results.put((i, True, fn(job)))
        except BaseException as e:  # noqa: BLE001 - the driver raises it
            results.put((i, False, e))


def _run_local(fn, jobs, workers, progress, desc, init=None) -> list:
    """The jobs on ``workers`` processes of this machine (``_pool_context``: no inherited sockets or threads), each
    worker taking job after job. The workers are this function's own, not a multiprocessing.Pool's: on Ctrl-C they are
    killed and reaped at once (a Pool's terminate waited on workers whose trial took its SIGTERM as a request to end an
    episode)."""
    ctx = _pool_context()
    tasks, out = ctx.Queue(), ctx.Queue()
    for i, job in enumerate(jobs):
        tasks.put((i, job))
    procs = [ctx.Process(target=_local_worker, args=(fn, tasks, out, init, dict(os.environ)), daemon=True)
             for _ in range(min(workers, len(jobs)))]
    for _ in procs:
        tasks.put(None)
    bar = _bar(len(jobs), desc, progress)
    results: list = []
    try:
        if ctx.get_start_method() == "forkserver":
            from multiprocessing import forkserver

            with _ctrl_c_ignored():
                forkserver.ensure_running()  # the server born ignoring Ctrl-C: the driver's to handle
            ready = ctx.Process(target=_ready, daemon=True)  # its preload (a cold numba cache: a compile) waited out
            ready.start()  # while Ctrl-C still ends the driver
            ready.join()
        with _ctrl_c_ignored():  # workers born ignoring Ctrl-C
            for p in procs:
                p.start()
        while len(results) < len(jobs):
            try:
                _, ok, r = out.get(timeout=1.0)
            except queue.Empty:
                dead = [p for p in procs if p.exitcode not in (None, 0)]
                if dead:
                    raise RuntimeError(f"a worker process died (exit code {dead[0].exitcode}) with "
                                       f"{len(jobs) - len(results)} job(s) left") from None
                continue
            if not ok:
                raise r
            results.append(r)
            bar.update(1)
    finally:  # done, failed or interrupted: every worker gone before this returns (the jobs are in-process simulations)
        for p in procs:
            if p.is_alive():
                p.kill()
        for p in procs:
            if p.pid is not None:  # (an interrupted start leaves some unstarted)
                p.join()
        bar.close()
    return results


# ----------------------------------------------------------------------------- Ray


def materialize(name: str, digest: str, data: bytes) -> str:
    """The shipped file ``name`` with content ``data`` on this node: cache/<sha256>/<name>, written once, atomically."""
    d = Path(os.environ.get("GAC_RAY_CACHE", Path(tempfile.gettempdir()) / "gac_ray_files")) / digest
    path = d / name
    if not path.exists():
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f".{name}.{os.getpid()}"
        tmp.write_bytes(data)
        os.replace(tmp, path)
    return str(path)


def _remote_call(fn, job: dict, shipped: dict) -> object:
    """On the node: put the shipped files in place of the driver's paths, then run the job."""
    job = dict(job)
    for key, (name, digest, data) in shipped.items():
        job[key] = materialize(name, digest, data)
    return fn(job)


def _reachable(address: str, timeout_s: float = 3.0) -> None:
    """A cluster address that answers no TCP connect is one line now (Ray itself retries for minutes)."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if address == "auto":
        return
    if not sep or not port.isdigit():
        raise UsageError(f"--address: expected HOST:PORT of a Ray head (or 'auto'), got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise UsageError(f"--address: no Ray cluster answers at {address} ({e.strerror or e}); "
                         "`ray start --head` prints the address to give") from None


def _init_ray(address: str | None, workers: int):
    import ray

    if ray.is_initialized():
        return ray
    if address is not None:
        _reachable(address)
    kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        if address is None:
            ray.init(num_cpus=workers, **kw)  # a local instance for this run, stopped at its end
        else:
            ray.init(address=address, **kw)
    except (ConnectionError, RuntimeError, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UsageError(f"--address: cannot join a Ray cluster at {address or '(local)'}: {first}") from None
    log.info("ray_joined", address=address or "local", resources=ray.cluster_resources())
    return ray


def _run_ray(fn, jobs, workers, address, progress, desc, files) -> list:
    import ray as _ray

    joined_here = not _ray.is_initialized()
    ray = _init_ray(address, workers)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_remote_call)
        refs: dict[str, object] = {}  # local path -> (name, digest, object ref): each file read and put once

        def ship(job: dict) -> dict:
            out = {}
            for key in files:
                p = job.get(key)
                if not p or not os.path.isfile(p):
                    continue
                if p not in refs:
                    data = Path(p).read_bytes()
                    refs[p] = (Path(p).name, hashlib.sha256(data).hexdigest(), data)
                out[key] = refs[p]
            return out

        results, pending = [], []
        queue = list(jobs)
        fn_ref = ray.put(fn)
        shipped_refs: dict[tuple, object] = {}
        with _bar(len(jobs), desc, progress) as bar:
            while queue or pending:
                while queue and len(pending) < workers:
                    job = queue.pop(0)
                    s = ship(job)
                    key = tuple(sorted((k, v[1]) for k, v in s.items()))
                    if key not in shipped_refs:
                        shipped_refs[key] = ray.put(s)
                    pending.append(remote.remote(fn_ref, job, shipped_refs[key]))
                done, pending = ray.wait(pending, num_returns=1)
                results.extend(ray.get(done))
                bar.update(len(done))
        return results
    finally:
        if joined_here:  # a local instance stops; from a cluster the driver only disconnects
            ray.shutdown()
