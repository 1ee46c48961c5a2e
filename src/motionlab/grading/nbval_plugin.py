"""The grader's pytest plugin, loaded beside nbval in each grading subprocess (``-p motionlab.grading.nbval_plugin``).

Hooks only, and inert unless ``--motionlab-report-fd`` is given. It

- writes one JSON line per notebook cell to that file descriptor: how the cell ended, told
  apart by exception class (nbval's ``NbCellError``, pytest's skip) and by the state nbval
  leaves (its ``timed_out`` flag, the kernel alive or not, the cell's duration against
  ``--nbval-cell-timeout``), never by the text of a message;
- notices a dead kernel at once: a watchdog thread polls the kernel process while a cell
  runs and interrupts the waiting main thread (nbval alone would wait for the cell timeout);
- sets the kernel's memory limit (``RLIMIT_AS``, ``--motionlab-memory``; the kernel inherits it)
  and gives nbval's cells a longer wait for their last output (``--motionlab-output-wait``).

It uses nbval's public surface only (its options, ``NbCellError``, the items' ``cell_num``,
``cell``, ``output_timeout``, ``test_outputs`` and the notebook's ``kernel`` and ``timed_out``),
tested with nbval 0.11 (see the range in pyproject.toml).
"""

from __future__ import annotations

import json
import os
import signal
import threading

import pytest
from nbval.plugin import NbCellError

__all__ = ["KernelDied"]

_POLL_SECONDS = 0.25
_STATE = pytest.StashKey[dict]()
_BEFORE = pytest.StashKey[dict]()


class KernelDied(RuntimeError):
    """The notebook's kernel process ended while a cell was running."""


def pytest_addoption(parser):
    group = parser.getgroup("motionlab", "motionlab grading (used by `motionlab grade`)")
    group.addoption("--motionlab-report-fd", type=int, default=None, metavar="FD",
                    help="write one JSON line per notebook cell to this open file descriptor")
    group.addoption("--motionlab-memory", type=int, default=0, metavar="MB",
                    help="address-space limit of this process and the kernel it starts, 0 for none")
    group.addoption("--motionlab-output-wait", type=float, default=None, metavar="SECONDS",
                    help="how long nbval waits for a cell's last output (nbval's own default is 5 s)")


def _limit_resources(memory_mb: int) -> None:
    try:
        import resource
    except ImportError:  # not POSIX: no limits
        return
    try:
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        if memory_mb > 0:
            limit = memory_mb * 2**20
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))  # hard limit too: the kernel cannot raise it
    except (ValueError, OSError):
        pass


def _kernel_process(kernel):
    """The kernel's ``subprocess.Popen`` (jupyter_client's local provisioner), or None."""
    provisioner = getattr(getattr(kernel, "km", None), "provisioner", None)
    return getattr(provisioner, "process", None)


def exit_description(kernel) -> str:
    process = _kernel_process(kernel)
    code = process.poll() if process is not None else None
    if code is None:
        return "the kernel process ended"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        extra = ": often the system's out-of-memory killer" if name == "SIGKILL" else ""
        return f"the kernel was killed by {name}{extra}"
    return f"the kernel exited with code {code}"


def pytest_configure(config):
    fd = config.getoption("motionlab_report_fd")
    if fd is None:
        return
    _limit_resources(config.getoption("motionlab_memory"))
    state = {"out": os.fdopen(fd, "w", encoding="utf-8"), "watching": None, "pid_sent": False}
    config.stash[_STATE] = state

    def on_kernel_death(signum, frame):
        kernel = state["watching"]
        if kernel is None or _stopped_by_nbval(kernel):  # the cell ended, or nbval stops the kernel itself
            return
        state["watching"] = None
        try:
            kernel.kc.stop_channels()
        except Exception:  # noqa: BLE001 - best effort on a dead kernel
            pass
        raise KernelDied(exit_description(kernel))

    signal.signal(signal.SIGUSR1, on_kernel_death)


def _write(config, record: dict) -> None:
    state = config.stash.get(_STATE, None)
    if state is not None:
        state["out"].write(json.dumps(record) + "\n")
        state["out"].flush()


def pytest_collection_modifyitems(session, config, items):
    wait = config.getoption("motionlab_output_wait")
    if _STATE not in config.stash or wait is None:
        return
    for item in items:
        if hasattr(item, "output_timeout"):
            item.output_timeout = wait


def _stopped_by_nbval(kernel) -> bool:
    """nbval stops a kernel it could not interrupt (jupyter_client marks it ``shutting_down`` first)."""
    manager = getattr(kernel, "km", None)
    return manager is None or bool(getattr(manager, "shutting_down", False))


def _watch(state: dict, kernel, stop: threading.Event, main: int) -> None:
    process = _kernel_process(kernel)
    while process is not None and not stop.wait(_POLL_SECONDS):
        if process.poll() is not None:
            if state["watching"] is kernel and not _stopped_by_nbval(kernel):
                signal.pthread_kill(main, signal.SIGUSR1)
            return


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    state = item.config.stash.get(_STATE, None)
    kernel = getattr(item.parent, "kernel", None)
    if state is None or not hasattr(item, "cell_num") or kernel is None:
        yield
        return
    if not state["pid_sent"]:
        state["pid_sent"] = True
        _write(item.config, {"kernel_pid": getattr(getattr(kernel.km, "provisioner", None), "pid", None)})
    alive = kernel.is_alive()
    item.stash[_BEFORE] = {"alive": alive, "timed_out": bool(item.parent.timed_out)}
    stop = threading.Event()
    watcher = threading.Thread(target=_watch, args=(state, kernel, stop, threading.main_thread().ident), daemon=True)
    state["watching"] = kernel if alive else None
    if alive:
        watcher.start()
    try:
        yield
    finally:
        state["watching"] = None
        stop.set()
        if alive:
            watcher.join()


def pytest_runtest_makereport(item, call):
    if _STATE not in item.config.stash or not hasattr(item, "cell_num"):
        return None
    if call.when == "teardown" or (call.when == "setup" and call.excinfo is None):
        return None
    _write(item.config, describe_cell(item, call))
    return None


def describe_cell(item, call) -> dict:
    """How one cell ended, as a JSON-able record (``kind`` is one of pass, raised, timeout, died,
    dead, skipped, no-kernel, other)."""
    outputs = getattr(item, "test_outputs", None) or []
    stdout = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream" and o.get("name") == "stdout")
    lines = [line for line in stdout.splitlines() if line.strip()]
    record = {"cell": item.cell_num, "stdout": lines[-1][:300] if lines else ""}
    exc = call.excinfo.value if call.excinfo is not None else None
    before = item.stash.get(_BEFORE, {"alive": True, "timed_out": False})
    error = next((o for o in outputs if o.get("output_type") == "error"), None)
    if call.when == "setup":
        record.update(kind="no-kernel", message=f"{type(exc).__name__}: {exc}")
    elif exc is None:
        record.update(kind="pass")
    elif isinstance(exc, pytest.skip.Exception):
        record.update(kind="skipped")
    elif isinstance(exc, KernelDied):
        record.update(kind="died", message=str(exc))
    elif not before["alive"]:
        record.update(kind="dead", message=exit_description(item.parent.kernel))
    elif isinstance(exc, NbCellError) and call.duration >= item.config.getoption("nbval_cell_timeout"):
        # nbval interrupted the cell at its time limit; if the interrupt did not take, it stopped the kernel.
        record.update(kind="timeout", stalled=False, stopped=not item.parent.kernel.is_alive())
    elif isinstance(exc, NbCellError) and item.parent.timed_out and not before["timed_out"]:
        # the cell ended in time, but its last output never came: nbval gave up waiting and stopped the kernel
        record.update(kind="timeout", stalled=True, stopped=True)
    elif isinstance(exc, NbCellError):
        record.update(kind="raised", ename=error.get("ename") if error else None,
                      evalue=error.get("evalue") if error else str(exc))
    else:
        record.update(kind="other", message=f"{type(exc).__name__}: {exc}")
    return record
