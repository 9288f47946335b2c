"""Run a sweep on a Dask cluster: a LocalCluster of process workers by default, or an existing one.

What is done (an item whose ``row.json`` is on disk) is skipped; the rest is submitted, one task
per item; each task's row is written by the worker as soon as the item is done, and the table is
assembled from those rows at the end (so a killed sweep loses at most the items in flight).

Ctrl-C reaches only this coordinator: the workers are started with SIGINT ignored and their render
processes run in process groups of their own.  It stops submitting, cancels what has not started,
gives the items in flight :data:`GRACE_S` seconds to finish, writes the table and ends with one line
(``scripts/sweep.py`` exits 130).  An item that failed for the machinery's sake (a worker or render
process that died, a lost scheduler, a result that did not deserialise) has an ``infrastructure``
error row and is rendered again by the next run; only errors of the input stay.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import logging
import os
import signal
import sys
import time

from . import table
from .spec import Spec, plan
from .worker import INFRASTRUCTURE, RETRIED, ROOT, ROW_FILE, write_row

GRACE_S = 5.0
"""Seconds an interrupted sweep waits for the items in flight before it cancels them."""


class SweepError(RuntimeError):
    """The cluster cannot run the sweep (no scheduler there, workers without the project); one line."""


def default_workers() -> int:
    """One worker per core this process may use (each worker renders on its own)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def read_row(item: dict) -> dict | None:
    try:
        with open(os.path.join(item["dir"], ROW_FILE), encoding="utf-8") as fh:
            row = json.load(fh)
    except (OSError, ValueError):
        return None
    return row if row.get("item") == item["item"] else None


def spawnable_sys_path() -> None:
    """Move the folders Blender put in front of ``sys.path`` to its end (for spawned children).

    A spawned process starts with its parent's ``sys.path``.  Once ``bpy`` is imported, that path
    begins with Blender's ``scripts/modules``, whose pure-Python ``bpy`` package then shadows the
    real module in site-packages (the child fails with "No module named '_bpy'").  At the end of
    the path those folders still serve every other Blender module.
    """
    marker = os.sep + "bpy" + os.sep
    blender = [p for p in sys.path if marker in p and os.sep + "scripts" in p]
    if blender:
        sys.path[:] = [p for p in sys.path if p not in blender] + blender


def local_cluster(n_workers: int):
    """A LocalCluster of ``n_workers`` spawned process workers, one thread each.

    ``bpy`` is not fork-safe: workers are spawned (never forked).  Each worker's render process
    gets ``cores / workers`` llvmpipe threads (``LP_NUM_THREADS``) unless it is set already, so the
    workers share the cores instead of fighting over them.
    """
    import dask
    from distributed import LocalCluster

    env = {"PYTHONPATH": os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH")) if p)}
    if "LP_NUM_THREADS" not in os.environ:
        env["LP_NUM_THREADS"] = str(max(1, default_workers() // n_workers))
    spawnable_sys_path()  # nannies spawn (and re-spawn) workers from this process, now and later
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}), _sigint_ignored():
        return LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            # any free port: several sweeps (or engineers) on one machine must not fight over 8787; without bokeh
            # the scheduler still serves its HTTP routes (health, metrics) there, just no dashboard pages
            dashboard_address=":0",
            env=env,
            silence_logs=logging.ERROR,
        )


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while the cluster's processes start: they inherit it (Python keeps an ignored SIGINT
    ignored), so a Ctrl-C in the terminal reaches only the coordinator, not every worker with a traceback."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to change
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit="item", file=sys.stderr, dynamic_ncols=True)


def run(
    spec: Spec,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    retry_errors: bool = False,
    log=print,
) -> dict:
    """Render every item of ``spec`` not done yet; write the results table; return a summary."""
    start = time.perf_counter()
    items = plan(spec)
    os.makedirs(spec.out, exist_ok=True)
    for w in spec.warnings:
        log(f"sweep: warning: {w}")
    todo, retried = [], 0
    for it in items:
        row = read_row(it)
        again = row is not None and row.get("error") and (retry_errors or row.get("error_kind") in RETRIED)
        if row is None or again:
            todo.append(it)
            retried += bool(again)
    summary = {
        "items": len(items),
        "skipped": len(items) - len(todo),
        "rendered": 0,
        "errors": 0,
        "workers": 0,
        "dashboard": None,
        "out": spec.out,
        "interrupted": False,
    }
    again_note = f" ({retried} of them again after an error)" if retried else ""
    log(f"sweep: {len(items)} items, {summary['skipped']} done already, {len(todo)} to render{again_note}")
    try:
        if todo:
            summary.update(_submit(spec, todo, workers, scheduler, progress, log))
    finally:  # interrupted or not, the table holds every row on disk
        rows = [r for r in (read_row(it) for it in items) if r is not None]
        summary["table"] = table.write(spec.out, rows)
        bad = [r for r in rows if r.get("error")]
        summary["errors_total"] = len(bad)
        summary["error_items"] = [
            f"{r['item']} ({r.get('mesh_name')}, {r.get('technique')}): {str(r['error'])[:120]}" for r in bad
        ]
        summary["done"] = len(rows)
        summary["seconds"] = time.perf_counter() - start
    if not summary["interrupted"]:
        log(
            f"sweep: {summary['rendered']} rendered ({summary['errors']} with errors), {summary['skipped']} skipped, "
            f"in {summary['seconds']:.1f} s; table: {', '.join(summary['table'])}"
        )
    return summary


def _dashboard_link(client) -> str | None:
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        return client.dashboard_link
    except Exception:  # noqa: BLE001 - no dashboard is not an error
        return None


def _collect(fut, by_key, out, bar) -> None:
    """One finished future: its row (an ``infrastructure`` error row when the task itself failed)."""
    try:
        row = fut.result()
    except Exception as exc:  # noqa: BLE001 - the worker died three times on this item, a lost scheduler, ...
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        row = write_row(by_key[fut.key], {"error": text, "worker": None, "error_kind": INFRASTRUCTURE})
    out["rendered"] += 1
    out["errors"] += bool(row.get("error"))
    if bar is not None:
        bar.update(1)
        if row.get("error"):
            bar.set_postfix(errors=out["errors"])
    fut.release()


def _wind_down(client, futures, out) -> None:
    """After Ctrl-C: cancel what has not started, give the items in flight :data:`GRACE_S` seconds, cancel the
    rest (their items have no row and render on the next run).  A second Ctrl-C cuts the wait short."""
    from distributed import wait

    try:
        processing = set()
        for tasks in client.processing().values():
            processing.update(tasks)
        waiting = [f for f in futures if not f.done() and f.key not in processing]
        if waiting:
            client.cancel(waiting)
        flight = [f for f in futures if not f.done() and f.key in processing]
        if flight:
            with contextlib.suppress(Exception):
                wait(flight, timeout=GRACE_S)
        out["rendered"] += sum(1 for f in flight if f.done() and f.status == "finished")
        client.cancel([f for f in futures if not f.done()])
    except KeyboardInterrupt:
        pass


def _submit(spec, todo, workers, scheduler, progress, log) -> dict:
    from distributed import Client, as_completed

    from .worker import SweepPlugin, run_item

    cluster = None
    t0 = time.perf_counter()
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"cannot reach the Dask scheduler at {scheduler} ({exc})") from None
    else:
        n = workers or default_workers()
        cluster = local_cluster(min(n, len(todo)))
        client = Client(cluster)
    out = {"rendered": 0, "errors": 0, "interrupted": False}
    bar = None
    try:
        try:
            client.register_plugin(SweepPlugin(), name=SweepPlugin.name)
        except Exception as exc:  # noqa: BLE001 - what a worker raised while loading the plugin
            raise SweepError(
                f"the Dask workers cannot load the sweep code ({' '.join(str(exc).split())}); start them in the "
                "project's environment with PYTHONPATH=<checkout>"
            ) from None
        out["workers"] = len(client.scheduler_info(n_workers=-1)["workers"])
        if not out["workers"]:
            log("sweep: the cluster has no workers yet: items wait for workers to join")
        out["cluster_s"] = time.perf_counter() - t0
        link = _dashboard_link(client) if scheduler or importlib.util.find_spec("bokeh") else None
        if link:
            out["dashboard"] = link
            log(f"sweep: dashboard {link}")
        log(f"sweep: {out['workers']} worker(s) at {client.scheduler.address}")
        t1 = time.perf_counter()
        futures = client.map(run_item, todo, key=[f"sweep-{it['item']}" for it in todo], pure=False)
        by_key = {f.key: it for f, it in zip(futures, todo)}
        bar = _progress(len(todo), progress)
        try:
            for fut in as_completed(futures):
                _collect(fut, by_key, out, bar)
        except KeyboardInterrupt:
            out["interrupted"] = True
            _wind_down(client, futures, out)
        out["render_s"] = time.perf_counter() - t1
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return out
