"""ROS test fixtures shared by the node tests (test_node_*.py and other nodes' tests).

Isolation: every test gets its own ``ROS_DOMAIN_ID`` (claimed with a lock file so parallel
test runs on one machine never share one) and discovery is limited to localhost. Child
processes are started as a user would (the colcon-installed executable with
``--ros-args --params-file``) and are always killed. Waits are bounded loops that spin an
rclpy executor; no bare sleeps.

Fixtures
--------
``ros_domain``   the test's ROS_DOMAIN_ID (also exported to the environment of children).
``ros``          a :class:`RosHarness`: an rclpy test node with its own Context and executor,
                 ``spin_until(pred, timeout_s)``, ``collect(...)``, ``make_node(...)``.
``launch_exe``   ``launch_exe('sim', params_files, extra_args)`` -> :class:`NodeProcess`.
``params_file``  ``params_file(**overrides)`` -> a ROS params YAML in tmp_path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import errno
import os
import signal
import subprocess
import sys
import time
from typing import Any, Callable, Dict, List, Optional

import pytest
import yaml

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('AMENT_PREFIX_PATH', os.path.join(sys.prefix))

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG_DIR = os.path.join(REPO, 'config')
DOMAIN_LOCK_DIR = os.path.join('/tmp', f'vehicle_longdyn_ros_domains_{os.getuid()}')
# Domain ids whose Fast DDS ports are valid on every host (0..101 minus the usual default 0).
DOMAIN_IDS = range(1, 102)
START_TIMEOUT_S = 120.0     # first start compiles the numba kernel; cached afterwards
STOP_TIMEOUT_S = 20.0
# The first sim of a session after a fresh build compiles the kernel (75-140 s on a loaded
# 2-core machine) before it answers anything; a test whose other node waits less than that
# (the coast-down node's sim_timeout_s, 30 s) would fail on the compile, not on what it tests.
WARM_UP_TIMEOUT_S = 900.0
WARM_UP_LINE = 'warm-up: the physics kernel is ready'
_kernel_warm = []


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError as exc:
        return exc.errno == errno.EPERM
    return True


def claim_domain_id() -> int:
    """Claim a free ROS_DOMAIN_ID for this process (lock file with the owner pid)."""
    os.makedirs(DOMAIN_LOCK_DIR, exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)
    ids = list(DOMAIN_IDS)
    for domain in ids[start:] + ids[:start]:
        path = os.path.join(DOMAIN_LOCK_DIR, f'{domain}.lock')
        for _ in range(2):
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    with open(path) as stream:
                        owner = int(stream.read().strip() or 0)
                except (OSError, ValueError):
                    owner = 0
                if owner and _pid_alive(owner):
                    break
                try:
                    os.unlink(path)   # stale lock of a dead run
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, 'w') as stream:
                stream.write(str(os.getpid()))
            return domain
    raise RuntimeError(f'no free ROS_DOMAIN_ID in {DOMAIN_IDS} (locks in {DOMAIN_LOCK_DIR})')


def release_domain_id(domain: int) -> None:
    try:
        os.unlink(os.path.join(DOMAIN_LOCK_DIR, f'{domain}.lock'))
    except FileNotFoundError:
        pass


@pytest.fixture
def ros_domain(monkeypatch):
    """Claim a ROS_DOMAIN_ID for this test alone, exported for rclpy contexts and children."""
    domain = claim_domain_id()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    try:
        yield domain
    finally:
        release_domain_id(domain)


def forked_child_status(lock, child: Callable[[], bool], alarm_s: int = 10) -> int:
    """Fork while holding ``lock`` (as if another thread were inside the code it guards) and
    run ``child()`` in the child: the child's exit code, 0 if it returned true, 2 if false,
    and -SIGALRM if it hung for ``alarm_s`` (e.g. on the copied lock)."""
    import warnings
    with lock:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', DeprecationWarning)     # fork of a threaded process
            pid = os.fork()
        if pid == 0:                                  # the child
            status = 3
            try:
                signal.alarm(alarm_s)
                status = 0 if child() else 2
            finally:
                os._exit(status)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def installed_executable(name: str) -> str:
    """Return the colcon-installed executable (what ``ros2 run vehicle_longdyn NAME`` runs)."""
    from ament_index_python.packages import get_package_prefix
    path = os.path.join(get_package_prefix('vehicle_longdyn'), 'lib', 'vehicle_longdyn', name)
    assert os.access(path, os.X_OK), f'{path} is not installed: colcon build and source it'
    return path


@dataclass
class NodeProcess:
    """A started executable; output goes to files so a chatty child never blocks."""

    proc: subprocess.Popen
    log_path: str
    returncode: Optional[int] = None

    def output(self) -> str:
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read()

    def running(self) -> bool:
        return self.proc.poll() is None

    def interrupt(self, sig: int = signal.SIGINT, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """Send ``sig`` and wait (bounded) for the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            self.returncode = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
        return self.returncode

    def wait(self, timeout_s: float = START_TIMEOUT_S) -> Optional[int]:
        try:
            self.returncode = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None
        return self.returncode

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.returncode = self.proc.wait(timeout=STOP_TIMEOUT_S)


def spawn(cmd: List[str], log_path: str, ros_domain: int, cwd,
          env: Optional[Dict[str, str]] = None) -> NodeProcess:
    """Start ``cmd`` in the test's ROS domain, its output to ``log_path``."""
    child_env = dict(os.environ, PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0',
                     ROS_DOMAIN_ID=str(ros_domain))
    child_env.update(env or {})
    with open(log_path, 'w') as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=child_env,
                                cwd=str(cwd))
    return NodeProcess(proc, log_path)


def warm_installed_kernel(ros_domain: int, tmp_path) -> None:
    """Once per session: start the installed sim until its kernel is compiled and cached.

    The sim compiles (or loads from the numba cache in the install tree) before its timers
    start and logs :data:`WARM_UP_LINE`; every later start loads the cache in about 0.1 s.
    """
    if _kernel_warm:
        return
    node = spawn([installed_executable('sim'), '--ros-args', '--params-file',
                  config_path('sedan.yaml')], os.path.join(str(tmp_path), 'sim_warm_up.log'),
                 ros_domain, tmp_path)
    deadline = time.monotonic() + WARM_UP_TIMEOUT_S
    try:
        while node.running() and time.monotonic() < deadline:
            if WARM_UP_LINE in node.output():
                _kernel_warm.append(True)
                break
            time.sleep(0.2)
    finally:
        node.interrupt(signal.SIGINT, timeout_s=5.0)
        if node.running():
            node.kill()
    assert _kernel_warm, 'the installed sim did not warm up:\n' + node.output()


class Launcher:
    """Starts children in one ROS domain, their logs in ``workdir``; :meth:`stop_all` stops
    every one (SIGINT, then SIGKILL). The ``launch_exe`` fixture is one; the soak scripts
    (``test/soak_node.py``, ``test/coastdown_signals.py``) use it outside pytest.

    The first ``sim`` of the session is preceded by :func:`warm_installed_kernel`.
    """

    def __init__(self, ros_domain: int, workdir, stop_timeout_s: float = 5.0):
        self.ros_domain, self.workdir = ros_domain, str(workdir)
        self.stop_timeout_s = stop_timeout_s
        self.started: List[NodeProcess] = []

    def __call__(self, name: str, params_files=(), ros_args=(), args=(),
                 env: Optional[Dict[str, str]] = None, prefix=()) -> NodeProcess:
        """Start the installed executable ``name`` (``ros2 run vehicle_longdyn NAME``)."""
        if name == 'sim':
            warm_installed_kernel(self.ros_domain, self.workdir)
        # prefix: a wrapper command (``prlimit --fsize=N --``, ``setpriv ...``)
        cmd = [*prefix, installed_executable(name), *args]
        if params_files or ros_args:
            cmd.append('--ros-args')
            for path in params_files:
                cmd += ['--params-file', str(path)]
            cmd += list(ros_args)
        return self.command(name, cmd, env)

    def command(self, label: str, cmd: List[str],
                env: Optional[Dict[str, str]] = None) -> NodeProcess:
        """Start any command, its output to ``<workdir>/<label>_<n>.log``."""
        log_path = os.path.join(self.workdir, f'{label}_{len(self.started)}.log')
        node = spawn(cmd, log_path, self.ros_domain, self.workdir, env)
        self.started.append(node)
        return node

    def stop_all(self) -> None:
        for node in self.started:
            if node.running():
                node.interrupt(signal.SIGINT, timeout_s=self.stop_timeout_s)
            if node.running():
                node.kill()


@pytest.fixture
def launch_exe(ros_domain, tmp_path):
    """Start installed executables (a :class:`Launcher`); every one is stopped at teardown."""
    launcher = Launcher(ros_domain, tmp_path)
    try:
        yield launcher
    finally:
        launcher.stop_all()


@pytest.fixture
def params_file(tmp_path):
    """Write ``{dotted.name: value}`` overrides as a ROS params file (merged after a config)."""
    count = [0]

    def write(overrides: Dict[str, Any], raw: Optional[str] = None) -> str:
        count[0] += 1
        path = tmp_path / f'params_{count[0]}.yaml'
        if raw is not None:
            path.write_text(raw)
            return str(path)
        tree: Dict[str, Any] = {}
        for name, value in overrides.items():
            node = tree
            *groups, leaf = name.split('.')
            for group in groups:
                node = node.setdefault(group, {})
            node[leaf] = value
        path.write_text(yaml.safe_dump({'/**': {'ros__parameters': tree}}))
        return str(path)

    return write


def config_path(name: str) -> str:
    return os.path.join(CONFIG_DIR, name)


@dataclass
class Recorder:
    """Keeps every message of one subscription with its arrival index."""

    messages: List[Any] = field(default_factory=list)

    def __call__(self, msg):
        self.messages.append(msg)

    @property
    def last(self):
        return self.messages[-1] if self.messages else None

    def clear(self):
        self.messages.clear()


class RosHarness:
    """An rclpy test node with its own Context and SingleThreadedExecutor."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self.node = self.make_node('test_probe')

    def make_node(self, name: str, **kwargs):
        from rclpy.node import Node
        node = Node(name, context=self.context, **kwargs)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def add_node(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_once(self, timeout_s: float = 0.02) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float = 30.0) -> bool:
        """Spin until ``predicate()`` holds; False after ``timeout_s`` of wall time."""
        deadline = time.monotonic() + timeout_s
        while True:
            if predicate():
                return True
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, duration_s: float) -> None:
        """Spin for a wall duration (to let traffic flow; never the thing asserted)."""
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def record(self, msg_type, topic: str, qos=10, node=None) -> Recorder:
        rec = Recorder()
        (node or self.node).create_subscription(msg_type, topic, rec, qos)
        return rec

    def publisher(self, msg_type, topic: str, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def publish_until_matched(self, pub, msg, timeout_s: float = 30.0) -> None:
        """Wait for a subscriber on ``pub`` (bounded), then publish ``msg`` once."""
        assert self.spin_until(lambda: pub.get_subscription_count() > 0, timeout_s), \
            f'no subscriber on {pub.topic_name} within {timeout_s:g} s'
        pub.publish(msg)

    def call(self, client, request, timeout_s: float = 30.0):
        assert self.spin_until(lambda: client.service_is_ready(), timeout_s), \
            f'service {client.srv_name} not available within {timeout_s:g} s'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout_s), f'{client.srv_name}: no response'
        return future.result()

    def close(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown(timeout_sec=5.0)
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros(ros_domain):
    harness = RosHarness(ros_domain)
    try:
        yield harness
    finally:
        harness.close()
