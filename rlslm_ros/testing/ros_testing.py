"""Helpers for tests that talk ROS: an isolated domain, subprocess nodes that are always
killed, an in-process listener spinning in its own rclpy context, and in-process nodes under
test spun with a driver node by one executor."""

from __future__ import annotations

import contextlib
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile

# The source checkout: the tests and the perf benchmarks run from it.
ROOT = Path(__file__).resolve().parents[2]
PYTHON = sys.executable
# Seconds a process gets to exit on SIGINT before it is killed.
STOP_GRACE_S = 5.0


def ros_env(domain_id: int) -> dict[str, str]:
    """Environment for subprocesses: own domain, loopback discovery only."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        AMENT_PREFIX_PATH=str(ROOT / ".venv") if (ROOT / ".venv").is_dir() else env.get("AMENT_PREFIX_PATH", ""),
        MPLBACKEND="Agg",
        PYTHONUNBUFFERED="1",
        RCUTILS_LOGGING_BUFFERED_STREAM="0",
    )
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


def node_cmd(node: str, *params: str, lifecycle: bool = False) -> list[str]:
    """Arguments for ``python``: run ``rlslm_ros.nodes.<node>`` with ``-p name:=value`` params."""
    args = ["-m", f"rlslm_ros.nodes.{node}", *(["--lifecycle"] if lifecycle else []), "--ros-args"]
    for p in params:
        args += ["-p", p]
    return args


def finite_pose(msg: Any) -> bool:
    """Every float of a PoseStamped's pose is finite."""
    p, q = msg.pose.position, msg.pose.orientation
    return all(math.isfinite(v) for v in (p.x, p.y, p.z, q.x, q.y, q.z, q.w))


def wait_until(predicate: Callable[[], bool], timeout_s: float, period_s: float = 0.05) -> bool:
    """Poll ``predicate`` every ``period_s`` until it holds or ``timeout_s`` passes; its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()


def random_domain() -> int:
    """A domain id in 1..100 (random so parallel runs of other helpers do not cross-talk)."""
    return random.SystemRandom().randint(1, 100)


class Processes:
    """Start subprocesses with logs in a folder; :meth:`stop_all` ends every one of them."""

    def __init__(self, log_dir: Path, env: dict[str, str]) -> None:
        self.log_dir, self.env = log_dir, env
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, args: list[str]) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "wb")
        proc = subprocess.Popen([PYTHON, *args], stdout=log, stderr=subprocess.STDOUT, env=self.env, cwd=self.log_dir)
        log.close()
        self.procs.append((name, proc))
        return proc

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def stop(self, proc: subprocess.Popen) -> int | None:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        for _, proc in reversed(self.procs):
            self.stop(proc)


class Listener:
    """An rclpy node in a private context, spinning in a thread, recording what it receives."""

    def __init__(self, domain_id: int, name: str = "test_listener") -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[float, Any]]] = {}
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutdown races
                if not self.context.ok():
                    return
                raise

    def subscribe(self, msg_type: type, topic: str, qos: QoSProfile | int = 10, key: str | None = None) -> str:
        key = key or topic
        self.received.setdefault(key, [])

        def callback(msg: Any) -> None:
            with self.lock:
                self.received[key].append((time.monotonic(), msg))

        self.node.create_subscription(msg_type, topic, callback, qos)
        return key

    def messages(self, key: str) -> list[Any]:
        with self.lock:
            return [m for _, m in self.received.get(key, [])]

    def times(self, key: str) -> list[float]:
        with self.lock:
            return [t for t, _ in self.received.get(key, [])]

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, period_s: float = 0.05) -> bool:
        return wait_until(predicate, timeout_s, period_s)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=2.0)


@contextlib.contextmanager
def private_context() -> Iterator[Any]:
    """An rclpy context of its own on a random domain, shut down on exit."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random_domain())
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor: Any, predicate: Callable[[], bool], timeout_s: float, period_s: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` passes; the predicate's last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not predicate():
        executor.spin_once(timeout_sec=period_s)
    return predicate()


class InProcess:
    """Nodes under test and a driver node in one private context, spun by one executor.

    The nodes' throttled warnings (their ``_warn(key, message)``) are recorded on the way.

    :param context: the rclpy context the nodes were created in
    :param nodes: the nodes under test; :attr:`node` is the first
    """

    def __init__(self, context: Any, *nodes: Any) -> None:
        self.nodes = list(nodes)
        self.driver = rclpy.create_node("driver", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        for node in [*self.nodes, self.driver]:
            self.executor.add_node(node)
        self.warnings: list[str] = []
        for node in self.nodes:
            if hasattr(node, "_warn"):
                self._record(node)

    @property
    def node(self) -> Any:
        """The first node under test."""
        return self.nodes[0]

    def _record(self, node: Any) -> None:
        warn = node._warn

        def record(key: str, message: str) -> None:
            self.warnings.append(message)
            warn(key, message)

        node._warn = record

    def publisher(self, kind: type, topic: str, qos: QoSProfile | int = 10) -> Any:
        return self.driver.create_publisher(kind, topic, qos)

    def collect(self, kind: type, topic: str, qos: QoSProfile | int = 10) -> list[Any]:
        """A list that fills with the messages the driver receives on ``topic``."""
        out: list[Any] = []
        self.driver.create_subscription(kind, topic, out.append, qos)
        return out

    def spin(self, predicate: Callable[[], bool] = lambda: False, timeout_s: float = 0.5) -> bool:
        return spin_until(self.executor, predicate, timeout_s)

    def warned(self, fragment: str) -> list[str]:
        """The recorded warnings that contain ``fragment``."""
        return [w for w in self.warnings if fragment in w]

    def close(self) -> None:
        self.executor.shutdown()
        for node in [*self.nodes, self.driver]:
            node.destroy_node()
