"""Helpers shared by the rclpy nodes: QoS profiles, throttled warnings, main().

Parameters are declared by :mod:`vehicle_longdyn.nodes.parameters` (one system for every
node). A node class raises :class:`~vehicle_longdyn.io.config.ConfigError` from ``__init__``
when a parameter is bad; :func:`run_node` turns that into one line on stderr and exit status 2.
"""

from __future__ import annotations

import contextlib
import gc
import os
import re
import signal
import sys
import tempfile
import threading
import time
from typing import Any, Callable, Dict, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future
from rclpy.node import Node

from vehicle_longdyn import interfaces
from vehicle_longdyn.interfaces import rclpy_qos
from vehicle_longdyn.io.config import ConfigError
from vehicle_longdyn.nodes.help import NodeHelp, print_help_if_asked
from vehicle_longdyn.nodes.parameters import check_params_files

# The QoS profiles of vehicle_longdyn.interfaces (the reasons are given there) as rclpy objects.
INPUT_QOS = rclpy_qos(interfaces.INPUT_QOS)
OUTPUT_QOS = rclpy_qos(interfaces.OUTPUT_QOS)
SIM_OUTPUT_QOS = rclpy_qos(interfaces.SIM_OUTPUT_QOS)
CLOCK_QOS = rclpy_qos(interfaces.CLOCK_QOS)
CLOCK_SUB_QOS = rclpy_qos(interfaces.CLOCK_SUB_QOS)
RECORD_QOS = rclpy_qos(interfaces.RECORD_QOS)
MARKER_QOS = rclpy_qos(interfaces.MARKER_QOS)
METADATA_QOS = rclpy_qos(interfaces.METADATA_QOS)


class Throttle:
    """Per-key wall-clock throttle for warnings (rclpy throttles per call site, not per key)."""

    def __init__(self, period_s: float = 1.0, clock: Callable[[], float] = time.monotonic):
        self._period_s = period_s
        self._clock = clock
        self._last: Dict[str, float] = {}
        self.suppressed: Dict[str, int] = {}

    def ready(self, key: str) -> bool:
        """Return True when ``key`` was not reported within the period (and mark it)."""
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self._period_s:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1
            return False
        self._last[key] = now
        return True

    def take_suppressed(self, key: str) -> int:
        return self.suppressed.pop(key, 0)


def one_line(text: Any) -> str:
    """Collapse a (possibly multi-line) error message to one line."""
    return ' '.join(str(text).split())


def shutting_down(grace_s: float = 0.5) -> bool:
    """True when the ROS context is shut down or goes down within ``grace_s``.

    A SIGINT/SIGTERM shuts the context down from rclpy's signal handler; a callback running
    at that moment may fail (RCLError, or a RuntimeError from a handle being torn down) just
    before ``rclpy.ok()`` turns False. Such a failure is the interrupt, not a crash.
    """
    deadline = time.monotonic() + grace_s
    while rclpy.ok():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


def init_quietly(args: Optional[list]) -> None:
    """``rclpy.init(args=args)``, keeping back what rcl logs on stderr when it fails.

    rcl logs ``[ERROR] [rcl]: Failed to parse global arguments`` before it returns the error
    that rclpy raises (with the reason); the caller prints that reason as its one line. What
    rcl writes on a successful init is passed through.
    """
    sys.stderr.flush()
    with tempfile.TemporaryFile() as held:
        saved = os.dup(2)
        os.dup2(held.fileno(), 2)
        try:
            rclpy.init(args=args)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        held.seek(0)
        text = held.read()
    if text:
        os.write(2, text)


def rcl_reason(exc: BaseException) -> str:
    """rcl's error as one line, without its source locations (``, at /.../arguments.c:352``)."""
    text = re.sub(r',? at \S+\.c:\d+', '', one_line(exc))
    return text.replace('failed to initialize rcl: ', '')


def _ignore_signal(signum, frame) -> None:
    """A signal that has nothing left to stop."""


class _Deferral:
    depth = 0            # the main thread's nesting of interrupts_deferred()
    pending = False      # a SIGINT came inside it: raised when the outermost one ends


_DEFERRAL = _Deferral()


class interrupts_deferred:   # noqa: N801 - a context manager, named for its with-statement
    """A section of the main thread that a SIGINT does not cut short: its KeyboardInterrupt
    (:class:`InterruptOnce`) is raised when the outermost such section ends, not wherever
    the signal found the code. The coast-down node records each message it takes in one: an
    interrupt between taking a sample and writing it lost that sample from the bag (a fresh
    clone's suite at load 5: one sample missing before the last). A section that ends with
    an exception raises that one, not the KeyboardInterrupt (``run_node`` takes an exception
    while rclpy shuts down for the interrupt). In other threads a no-op (signals are handled
    in the main thread). What it does not cover: a SIGINT after rclpy took a message and
    before its callback entered the section, or in a timer's callback (``run_node``'s
    ``whole_callbacks`` covers those)."""

    __slots__ = ('_main',)

    def __enter__(self):
        self._main = threading.current_thread() is threading.main_thread()
        if self._main:
            _DEFERRAL.depth += 1
        return self

    def __exit__(self, exc_type, exc, tb):
        if not self._main:
            return False
        _DEFERRAL.depth -= 1
        if _DEFERRAL.depth == 0 and _DEFERRAL.pending:
            _DEFERRAL.pending = False
            if exc_type is None:
                raise KeyboardInterrupt
        return False


class InterruptOnce:
    """SIGINT raises KeyboardInterrupt once; after that, or once the node is stopping, never.

    Ctrl-C in a terminal reaches both ``ros2 launch`` and the node (one process group), and
    launch then forwards its own SIGINT: the node gets two, the second while it is shutting
    down. With Python's default handler the second raised KeyboardInterrupt wherever the
    node was (its clean-up, a bag being finished, a finalizer at interpreter exit: a traceback,
    or exit status -2 instead of 0). This handler sits under rclpy's (which shuts the context
    down and then calls it): the first SIGINT of a running node interrupts the spin as before;
    a later one, or any SIGINT after :meth:`stopping` (a SIGTERM, the end of the spin), is
    ignored. After rclpy's shutdown, :meth:`exiting` ignores SIGINT and SIGTERM for the rest
    of the process (rclpy restores SIGTERM's default, which would kill the exit). Inside
    :class:`interrupts_deferred` the KeyboardInterrupt waits for the section's end.
    """

    def __init__(self):
        self.stopped = False
        self.installed = False

    def __call__(self, signum, frame) -> None:
        if not self.stopped:
            self.stopped = True
            if _DEFERRAL.depth > 0:
                _DEFERRAL.pending = True
                return
            raise KeyboardInterrupt

    def install(self) -> None:
        """Put the handler in place (main thread only; rclpy.init must come after)."""
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self)
            # rclpy's shutdown puts back the SIGTERM handler it found at init; with the
            # default one there, a SIGTERM between that and exiting() would kill the exit
            signal.signal(signal.SIGTERM, _ignore_signal)
            self.installed = True

    def stopping(self) -> None:
        self.stopped = True

    def exiting(self) -> None:
        self.stopped = True
        if self.installed:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)


def run_node(node_factory: Callable[[], Node], args: Optional[list] = None,
             prog: str = 'node', *, until: Optional[Callable[[Node], Future]] = None,
             exit_status: Callable[[Node], int] = lambda node: 0,
             on_interrupt: Callable[[Node], Optional[int]] = lambda node: None,
             node_help: Optional[NodeHelp] = None, whole_callbacks: bool = False) -> int:
    """Run a node with the Jazzy ``main()`` pattern and return the exit status.

    The node spins until shutdown, or with ``until`` until the future it returns for the node
    is done; the status is then ``exit_status(node)``. 0 after SIGINT/SIGTERM (after calling
    ``on_interrupt(node)``) or a normal shutdown (a second SIGINT while the node stops, or
    any signal after rclpy's shutdown, is ignored: :class:`InterruptOnce`); 2 (and one line
    on stderr, no traceback) when the command line or the params file is bad.
    ``on_interrupt`` may return another status (the coast-down node: 1 when its bag could not
    be finished). With ``node_help``, ``-h``/``--help`` prints it and returns 0 before
    anything starts. With ``whole_callbacks`` the spin is one :class:`interrupts_deferred`
    section: a SIGINT never cuts a callback short (or the executor between taking a message
    and running its callback); rclpy's handler has shut the context down, the spin ends after
    the callback in progress, and the interrupt follows (the coast-down node's recording:
    every message taken is in the bag). For nodes whose callbacks are short.
    """
    argv = sys.argv if args is None else args
    if print_help_if_asked(node_help, argv):
        return 0
    try:
        check_params_files(argv)
    except ConfigError as exc:
        print(f'{prog}: {one_line(exc)}', file=sys.stderr)
        return 2
    interrupts = InterruptOnce()
    interrupts.install()      # before rclpy.init: rclpy's handler calls it after its own
    try:
        init_quietly(args)
    except Exception as exc:  # noqa: BLE001 - rcl reports a bad --ros-args/params file here
        print(f'{prog}: invalid command line or params file: {rcl_reason(exc)}',
              file=sys.stderr)
        return 2
    node = None
    status = 0
    try:
        node = node_factory()
        gc.freeze()   # start-up objects out of the collector's way: fewer pauses at run time
        with interrupts_deferred() if whole_callbacks else contextlib.nullcontext():
            if until is None:
                rclpy.spin(node)
            else:
                rclpy.spin_until_future_complete(node, until(node))
        if until is not None:
            interrupts.stopping()   # the run is over: a SIGINT now must not mark it interrupted
            status = exit_status(node)
    except ConfigError as exc:
        print(f'{prog}: {one_line(exc)}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupts.stopping()
        if node is not None:
            status = on_interrupt(node) or 0
    except Exception:
        interrupts.stopping()
        if not shutting_down():
            raise
        # SIGINT/SIGTERM shut the context down in the middle of a callback (a publish then
        # fails with RCLError or a torn-down handle): the same clean interrupt.
        if node is not None:
            status = on_interrupt(node) or 0
    finally:
        interrupts.stopping()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        interrupts.exiting()
    return status


__all__ = ['INPUT_QOS', 'OUTPUT_QOS', 'SIM_OUTPUT_QOS', 'CLOCK_QOS', 'CLOCK_SUB_QOS',
           'RECORD_QOS', 'MARKER_QOS', 'METADATA_QOS', 'InterruptOnce', 'interrupts_deferred',
           'run_node', 'Throttle', 'one_line', 'shutting_down']
