"""What runs on a Dask worker: :func:`run_item` hands an item to the worker's render process.

Each worker process owns one :class:`RenderProcess` (started at the first item, kept for all
later ones, stopped by :class:`SweepPlugin` when the worker closes, or at exit).  The render
process holds the GPU context, the renderer and the caches (see :mod:`.render_server` for why
it is a process of its own).  If it dies (a GPU fault, a crash in Blender), the item it was
rendering gets an error row and the next item starts a fresh one.

Error rows say what kind of error they hold (``error_kind``: :data:`INPUT`, :data:`INFRASTRUCTURE`,
:data:`INTERNAL`); the next run renders the infrastructure ones again by itself.

Every item's row is written atomically as ``row.json`` in the item's folder, after its images,
sidecar and passes: a row on disk means the item is done, whatever happens to the sweep later.
"""

from __future__ import annotations

import atexit
import os
import socket
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROW_FILE = "row.json"

INPUT, INFRASTRUCTURE, INTERNAL = "input", "infrastructure", "internal"
"""``error_kind`` of an error row: the item's own input (a bad mesh, a refused setting: stays an error), the
machinery (a render process or worker that died, a lost scheduler, a result that did not deserialise, a
worker without a GPU: retried by the next run), or anything else (kept, retried with ``--retry-errors``)."""
RETRIED = {INFRASTRUCTURE}

_PROCESS = None
_LOCK = threading.Lock()


class RenderProcess:
    """A child ``python`` process running :func:`shadow_addon.sweep.render_server.main`."""

    def __init__(self):
        from multiprocessing.connection import Connection

        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (ROOT, env.get("PYTHONPATH")) if p)
        code = f"from shadow_addon.sweep.render_server import main; main({theirs.fileno()})"
        self.proc = subprocess.Popen(
            [sys.executable, "-c", code],
            pass_fds=(theirs.fileno(),),
            env=env,
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,  # Blender's chatter; errors come back in the rows
            start_new_session=True,  # its own process group: a Ctrl-C in the terminal reaches the coordinator only
        )
        theirs.close()
        self.conn = Connection(ours.detach())
        hello = self._recv()
        self.pid = hello["pid"]
        self.gpu_error = hello.get("gpu_error")

    def _died(self) -> RenderProcessDied:
        code = self.proc.wait()
        how = f"signal {-code}" if code < 0 else f"exit code {code}"
        return RenderProcessDied(f"the render process died ({how})")

    def _recv(self):
        try:
            return self.conn.recv()
        except (EOFError, OSError) as exc:
            raise self._died() from exc

    def render(self, item: dict) -> dict:
        try:
            self.conn.send(item)
        except OSError as exc:
            raise self._died() from exc
        return self._recv()

    def close(self, timeout: float = 30.0) -> int | None:
        try:
            self.conn.send(None)
        except OSError:
            pass
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self.conn.close()
        return code


class RenderProcessDied(RuntimeError):
    pass


def _process() -> RenderProcess:
    global _PROCESS
    if _PROCESS is None or _PROCESS.proc.poll() is not None:
        _PROCESS = RenderProcess()
    return _PROCESS


def stop() -> int | None:
    """Stop this worker's render process (it frees its GPU objects first); return its exit code."""
    global _PROCESS
    with _LOCK:
        proc, _PROCESS = _PROCESS, None
    return proc.close() if proc is not None else None


def _worker_name() -> str:
    try:
        from distributed import get_worker

        w = get_worker()
        return str(w.name if w.name is not None else w.address)
    except (ImportError, ValueError):
        return f"local-{os.getpid()}"


def write_row(item: dict, row: dict) -> dict:
    """The full table row of ``item`` (what the item was plus what came of it), written atomically."""
    from ..output import files

    full = {
        "item": item["item"],
        "mesh": item["mesh"],
        "mesh_name": item["mesh_name"],
        "technique": item["technique"],
        "settings": item["settings"],
        "settings_label": item["settings_label"],
        "rig": item["rig"],
        "camera": item["camera"],
        "width": item["width"],
        "height": item["height"],
    }
    full.update(row)
    full["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    files.write_json(os.path.join(item["dir"], ROW_FILE), full)
    return full


def run_item(item: dict) -> dict:
    """The Dask task: render one item in this worker's render process; always returns its row."""
    global _PROCESS
    start = time.perf_counter()
    with _LOCK:  # one item at a time per render process, whatever the worker's thread count
        try:
            proc = _process()
            row = proc.render(item)
        except RenderProcessDied as exc:
            _PROCESS = None
            row = {"error": str(exc), "error_kind": INFRASTRUCTURE}
        except Exception as exc:  # noqa: BLE001 - the render process could not even start
            row = {"error": f"cannot start a render process: {type(exc).__name__}: {exc}", "error_kind": INFRASTRUCTURE}
    row.setdefault("wall_s", time.perf_counter() - start)
    row["worker"] = _worker_name()
    return write_row(item, row)


def _plugin_base():
    try:
        from distributed.diagnostics.plugin import WorkerPlugin
    except ImportError:  # pragma: no cover - only without distributed
        return object
    return WorkerPlugin


class SweepPlugin(_plugin_base()):
    """Starts the render process when a worker joins (GPU context made before the first task) and
    stops it, freeing the renderer, when the worker closes."""

    name = "shadow-toolkit-sweep"

    def setup(self, worker):
        threading.Thread(target=_start, name="sweep-render-process", daemon=True).start()

    def teardown(self, worker):
        stop()


def _start() -> None:
    with _LOCK:
        try:
            _process()
        except Exception:  # noqa: BLE001 - the first item reports it as its error
            pass


@atexit.register
def _at_exit() -> None:
    try:
        stop()
    except Exception:  # noqa: BLE001 - exiting anyway
        pass
