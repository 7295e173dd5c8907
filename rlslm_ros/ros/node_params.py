"""Declaring node parameters with descriptors and ranges, validating changes, running a node.

Each node lists its parameters as :class:`ParamSpec` rows; :func:`declare_parameters` declares
them with ``ParameterDescriptor`` (description, ``FloatingPointRange``/``IntegerRange``,
read-only) and installs the callbacks: :func:`make_validator` refuses a bad value with a reason,
and :func:`integers_as_floats` takes a whole number for a decimal parameter
(``ros2 param set /policy_node sigma 1``, ``sigma: 3`` in a params file), as a double; rclpy
alone refuses it with a type error. A managed node's read-only parameters stay settable while it
is unconfigured and are re-read at configure (Nav2's convention).

:func:`run_node` is the shared ``main()`` (``--lifecycle`` picks the managed form, see
:mod:`rlslm_ros.ros.lifecycle`): ``rclpy.init()``, build, spin, shutdown in ``finally``; one
error line and exit code 2 for bad ROS arguments (a malformed ``-p``, a params file that does
not exist or does not parse), exit code 1 when the node cannot start.
"""

from __future__ import annotations

import argparse
import gc
import math
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

__all__ = ["ParamSpec", "NodeStartupError", "declare_all", "declare_parameters", "make_validator",
           "integers_as_floats", "parse_node_args", "run_node", "ros_args_error", "markdown_table",
           "update_readme_tables", "NODE_PARAMS", "DOC_TABLES", "EXIT_BAD_ARGS"]

# Every node's parameter table, by node name -> "module:attribute".
NODE_PARAMS = {
    "perception_stub_node": "rlslm_ros.nodes.perception_stub_node:PARAMS",
    "policy_node": "rlslm_ros.nodes.policy_node:PARAMS",
    "comfort_field_node": "rlslm_ros.nodes.comfort_field_node:PARAMS",
    "step_follower_node": "rlslm_ros.nodes.step_follower_node:PARAMS",
}
# Which document carries which nodes' tables (paths relative to the repository root).
# How often a node that keeps its context through Ctrl-C looks for the stop request (s).
STOP_POLL_S = 0.1
DOC_TABLES = {
    "README.md": ("policy_node", "comfort_field_node"),
    "docs/bases.md": ("step_follower_node", "perception_stub_node"),
}
# The exit code of bad command-line (ROS) arguments, as argparse uses for a usage error.
EXIT_BAD_ARGS = 2
# What a managed node's read-only parameters say in their descriptions.
READ_ONLY_ONCE_CONFIGURED = " (read-only once configured)"

# rclpy rejects range values off the step grid; 0 means any value in the range.
ANY_STEP = 0


class NodeStartupError(RuntimeError):
    """The node cannot start (bad parameter, missing model, ...); the message is one line."""


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    :param name: parameter name
    :param default: default value; its Python type fixes the parameter type
    :param description: shown by ``ros2 param describe``, with units
    :param low: inclusive lower bound for numbers (None: unbounded)
    :param high: inclusive upper bound for numbers (None: unbounded)
    :param choices: allowed strings
    :param read_only: may not change after start-up
    :param check: extra check returning a reason, or None when the value is fine
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None

    def descriptor(self, managed: bool = False) -> ParameterDescriptor:
        """The ParameterDescriptor rclpy enforces (type and range).

        :param managed: for a managed node, whose read-only parameters rclpy must let through
            while unconfigured (the node's validator refuses them once configured)
        """
        read_only = self.read_only and not managed
        description = self.description + (READ_ONLY_ONCE_CONFIGURED if self.read_only and managed else "")
        desc = ParameterDescriptor(name=self.name, description=description, read_only=read_only)
        if self.choices:
            desc.additional_constraints = f"one of: {', '.join(self.choices)}"
        if isinstance(self.default, bool):
            return desc
        if isinstance(self.default, float) and (self.low is not None or self.high is not None):
            low = -sys.float_info.max if self.low is None else float(self.low)
            high = sys.float_info.max if self.high is None else float(self.high)
            desc.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=float(ANY_STEP))]
        elif isinstance(self.default, int) and (self.low is not None or self.high is not None):
            low_i = -(2**63) if self.low is None else int(self.low)
            high_i = 2**63 - 1 if self.high is None else int(self.high)
            desc.integer_range = [IntegerRange(from_value=low_i, to_value=high_i, step=ANY_STEP)]
        return desc

    def reason_to_refuse(self, value: Any) -> str | None:
        """Why ``value`` is not acceptable, or None."""
        expected = type(self.default)
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
            return f"{self.name} must be of type {expected.__name__}, got {type(value).__name__} {value!r}"
        if isinstance(value, float) and not math.isfinite(value):
            return f"{self.name} must be finite, got {value!r}"
        if self.low is not None and value < self.low:
            return f"{self.name} must be >= {self.low}, got {value!r}"
        if self.high is not None and value > self.high:
            return f"{self.name} must be <= {self.high}, got {value!r}"
        if self.choices is not None and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}"
        return self.check(value) if self.check is not None else None


def _number_text(value: float) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e5:
        return str(int(value))
    return f"{value:g}"


def _default_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return "''" if value == "" else str(value)


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    """The parameter table of a node, as README.md shows it (``parameter | default | range | description``)."""
    rows = ["| parameter | default | range | description |", "|---|---|---|---|"]
    for spec in specs:
        if spec.choices:
            allowed = ", ".join(spec.choices)
        elif spec.low is not None or spec.high is not None:
            low = "-inf" if spec.low is None else _number_text(spec.low)
            high = "inf" if spec.high is None else _number_text(spec.high)
            allowed = f"{low} – {high}"
        else:
            allowed = ""
        if spec.read_only:
            allowed = f"{allowed}, read-only" if allowed else "read-only"
        description = spec.description.replace("|", "\\|")
        rows.append(f"| `{spec.name}` | `{_default_text(spec.default)}` | {allowed} | {description} |")
    return "\n".join(rows)


def update_readme_tables(text: str, nodes: Sequence[str] = DOC_TABLES["README.md"]) -> str:
    """``text`` with the ``<!-- params:NODE -->`` block of each of ``nodes`` regenerated from its PARAMS.

    :param text: a document (README.md by default; see :data:`DOC_TABLES`)
    :param nodes: the nodes whose blocks it must carry
    :raises ValueError: when a block is missing
    """
    import importlib

    for node in nodes:
        module, attr = NODE_PARAMS[node].split(":")
        table = markdown_table(getattr(importlib.import_module(module), attr))
        start, end = f"<!-- params:{node} -->", f"<!-- /params:{node} -->"
        if start not in text or end not in text:
            raise ValueError(f"README has no {start} ... {end} block")
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n{table}\n{end}{tail}"
    return text


def _float_overrides(node: Node, specs: Sequence[ParamSpec]) -> None:
    """Whole-number overrides (``-p sigma:=1``, ``sigma: 3`` in a params file) of decimal parameters, as doubles."""
    overrides = getattr(node, "_parameter_overrides", None)  # rclpy keeps the start-up overrides here
    if not isinstance(overrides, dict):
        return
    for spec in specs:
        given = overrides.get(spec.name)
        if isinstance(spec.default, float) and given is not None and given.type_ == Parameter.Type.INTEGER:
            overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE, float(given.value))


def integers_as_floats(specs: Sequence[ParamSpec]) -> Callable[[list[Parameter]], list[Parameter]]:
    """A pre-set-parameters callback that turns an integer for a decimal parameter into a double.

    rclpy checks the type before any on-set callback runs, so only this stage can accept
    ``ros2 param set /policy_node sigma 1``; the range is then checked as for any double.
    """
    decimal = {s.name for s in specs if isinstance(s.default, float)}

    def convert(params: list[Parameter]) -> list[Parameter]:
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.name in decimal and p.type_ == Parameter.Type.INTEGER else p for p in params]

    return convert


def declare_all(node: Node, specs: Sequence[ParamSpec], managed: bool = False) -> dict[str, Any]:
    """Declare every parameter; return their start-up values. Whole numbers given for decimal
    parameters at start-up are taken as doubles.

    :param node: the node
    :param specs: its parameters
    :param managed: a managed node: read-only parameters stay settable until configured
        (:meth:`ParamSpec.descriptor`)
    :raises NodeStartupError: one line naming the parameter when an override is refused
    """
    _float_overrides(node, specs)
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            value = node.declare_parameter(spec.name, spec.default, spec.descriptor(managed)).value
        except ParameterException as exc:
            first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise NodeStartupError(f"parameter {spec.name}: {first_line}") from None
        reason = spec.reason_to_refuse(value)
        if reason is not None:
            raise NodeStartupError(f"parameter {reason}")
        values[spec.name] = float(value) if isinstance(spec.default, float) else value
    return values


def make_validator(specs: Sequence[ParamSpec], locked: Callable[[], bool] | None = None
                   ) -> Callable[[list[Parameter]], SetParametersResult]:
    """An on-set-parameters callback that refuses a bad value with the reason.

    :param specs: the node's parameters
    :param locked: for a managed node: True while its read-only parameters may not change
        (configured); None for a plain node, whose descriptors make rclpy refuse them
    """
    by_name = {s.name: s for s in specs}

    def validate(params: list[Parameter]) -> SetParametersResult:
        for param in params:
            spec = by_name.get(param.name)
            if spec is None:
                continue  # e.g. use_sim_time, handled by rclpy
            if spec.read_only and locked is not None and locked():
                return SetParametersResult(successful=False, reason=(
                    f"{spec.name} is read-only while the node is configured: clean it up "
                    "(ros2 lifecycle set <node> cleanup), set it, then configure again"))
            reason = spec.reason_to_refuse(param.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    return validate


def declare_parameters(node: Node, specs: Sequence[ParamSpec], managed: bool = False,
                       locked: Callable[[], bool] | None = None) -> dict[str, Any]:
    """Declare ``specs`` (:func:`declare_all`) and install :func:`integers_as_floats` and
    :func:`make_validator`; return the start-up values.

    :param node: the node
    :param specs: its parameters
    :param managed: a managed node (read-only parameters settable until configured)
    :param locked: a managed node's "configured" test (see :func:`make_validator`)
    :raises NodeStartupError: one line naming the parameter when an override is refused
    """
    values = declare_all(node, specs, managed)
    node.add_pre_set_parameters_callback(integers_as_floats(specs))
    node.add_on_set_parameters_callback(make_validator(specs, locked if managed else None))
    return values


def ros_args_error(exc: BaseException) -> str:
    """The first sentence of rcl's error about bad ROS arguments, without rcl's source locations."""
    text = " ".join(str(exc).split())
    return text.split(", at /")[0].removeprefix("Failed to parse ROS arguments: ")


def parse_node_args(prog: str, description: str, args: Sequence[str] | None) -> argparse.Namespace:
    """The node's own (non-ROS) command-line options: ``--lifecycle``.

    :param prog: program name for usage and errors
    :param description: ``--help`` text
    :param args: the full argument list as in ``sys.argv`` (program name first, then
        ``--ros-args ...``); None for sys.argv
    """
    argv = list(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument(
        "--lifecycle",
        action="store_true",
        help="run as a managed (lifecycle) node: unconfigured at start, publishing only while active",
    )
    return parser.parse_args(remove_ros_args(argv)[1:])


def run_node(
    factory: Callable[[], Node],
    prog: str,
    args: Sequence[str] | None = None,
    managed_factory: Callable[[], Node] | None = None,
    description: str = "",
    keep_context_on_sigint: bool = False,
) -> int:
    """Initialise rclpy, build the node, spin it until shutdown; return the exit code.

    :param factory: builds the node (after ``rclpy.init``)
    :param prog: program name for the one-line start-up error
    :param args: command-line arguments as in ``sys.argv`` (ROS arguments included); None for sys.argv
    :param managed_factory: builds the managed (lifecycle) form, chosen by ``--lifecycle``
    :param description: the node's ``--help`` text
    :param keep_context_on_sigint: keep the rclpy context up through Ctrl-C and SIGTERM until the
        node is destroyed (a node that must publish on its way out, e.g. a zero velocity); the
        node's timers must wake the executor for the interrupt to be seen
    :return: 0, 1 when the node cannot start, :data:`EXIT_BAD_ARGS` for bad arguments
    """
    try:
        options = parse_node_args(prog, description, args)
        if options.lifecycle:
            if managed_factory is None:
                print(f"{prog}: error: --lifecycle is not supported by this node", file=sys.stderr)
                return EXIT_BAD_ARGS
            factory = managed_factory
        # With keep_context_on_sigint the node itself handles Ctrl-C (KeyboardInterrupt) and
        # SIGTERM, so the context is still up when destroy_node() sends its last messages.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO if keep_context_on_sigint else None)
    except rclpy_implementation.RCLInvalidROSArgsError as exc:
        print(f"{prog}: error: bad ROS arguments: {ros_args_error(exc)}", file=sys.stderr)
        return EXIT_BAD_ARGS
    stop = threading.Event()
    if keep_context_on_sigint:
        # Ctrl-C and SIGTERM only ask the spin loop below to stop: an exception raised inside
        # a callback or the executor's wait could be swallowed there and leave the node running.
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, lambda *_: stop.set())
    node: Node | None = None
    try:
        try:
            node = factory()
        except (NodeStartupError, FileNotFoundError, ValueError) as exc:
            if not rclpy.ok():  # interrupted while starting: the error is a consequence
                return 0
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 1
        except Exception:
            # Ctrl-C while the node is being built shuts the context down under it, so creating
            # the next publisher fails; that is an interrupted start, not a crash.
            if not rclpy.ok():
                return 0
            raise
        # Objects alive after start-up (modules, the node) stay forever; freezing them keeps
        # the cyclic GC from rescanning them, which otherwise adds tens of ms to rare callbacks.
        gc.freeze()
        try:
            if keep_context_on_sigint:
                executor = SingleThreadedExecutor()
                executor.add_node(node)
                while not stop.is_set() and rclpy.ok():
                    executor.spin_once(timeout_sec=STOP_POLL_S)
            else:
                rclpy.spin(node)
        except Exception:
            # A callback that runs into Ctrl-C's shutdown (its publisher's context is already
            # invalid) is a normal stop, not a crash.
            if rclpy.ok():
                raise
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except rclpy_implementation.RCLError:
            # The signal handler's own shutdown can land between try_shutdown's check and its
            # shutdown; a context that ended that way is the stop we wanted.
            if rclpy.ok():
                raise
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m rlslm_ros.ros.node_params [ROOT]``: regenerate the parameter tables of README.md
    and docs/bases.md (:data:`DOC_TABLES`) under the repository root ROOT (default: here)."""
    from pathlib import Path

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("root", nargs="?", type=Path, default=Path("."))
    args = parser.parse_args(argv)
    root = args.root.parent if args.root.is_file() else args.root  # README.md given: its folder
    for name, nodes in DOC_TABLES.items():
        path = root / name
        text = path.read_text(encoding="utf-8")
        updated = update_readme_tables(text, nodes)
        path.write_text(updated, encoding="utf-8")
        print(f"{path}: parameter tables {'updated' if updated != text else 'already current'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
