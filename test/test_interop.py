"""What a ROS user trips on with the upstream Jazzy tools: the README's commands, bad ROS
arguments as one line, read-only parameters of an unconfigured managed node, whole numbers for
decimal parameters, and bags that say they are Jazzy bags."""

import re
import signal
import subprocess

import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

from rlslm_ros.testing.ros_testing import PYTHON, ROOT, node_cmd, random_domain, ros_env

STARTUP_TIMEOUT_S = 60.0
README = (ROOT / "README.md").read_text(encoding="utf-8")
BAGS = ROOT / "test" / "bags"
# RMW_DURATION_INFINITE as rosbag2 on Jazzy records it, and the Foxy-era value it replaced.
JAZZY_INFINITE = {"sec": 9223372036, "nsec": 854775807}
FOXY_INFINITE = {"sec": 2147483647, "nsec": 4294967295}


def run(args, timeout_s=STARTUP_TIMEOUT_S):
    return subprocess.run([PYTHON, *args], env=ros_env(random_domain()), capture_output=True, text=True,
                          timeout=timeout_s, cwd="/")


# --- the README --------------------------------------------------------------------------------

def test_readme_params_file_command_works_from_anywhere_and_the_clis_are_reached_through_ros2_run():
    files = re.findall(r"--params-file (\$\(ros2 pkg prefix --share rlslm_ros\)\S+|\S+)", README)
    assert files and all(f.startswith("$(ros2 pkg prefix --share rlslm_ros)/config/") for f in files), files
    assert "ros2 run rlslm_ros rlslm-bag" in README
    assert "lib/rlslm_ros/" in README


def test_every_node_parameter_table_is_in_its_document_and_current():
    from rlslm_ros.ros.node_params import DOC_TABLES, NODE_PARAMS, update_readme_tables

    assert sorted(node for nodes in DOC_TABLES.values() for node in nodes) == sorted(NODE_PARAMS)
    for name, nodes in DOC_TABLES.items():
        text = (ROOT / name).read_text(encoding="utf-8")
        assert update_readme_tables(text, nodes) == text, f"run: python -m rlslm_ros.ros.node_params ({name})"


# --- bad ROS arguments: one line, exit code 2 -----------------------------------------------------

@pytest.mark.parametrize("ros_args, expected", [
    (["-p", "sigma"], "Couldn't parse parameter override rule: '-p sigma'"),
    # the README's old command, run from outside the source tree
    (["--params-file", "config/policy_node.yaml"],
     "Couldn't parse params file: '--params-file config/policy_node.yaml'"),
])
def test_bad_ros_arguments_are_one_error_line_and_exit_code_2(ros_args, expected):
    result = run(["-m", "rlslm_ros.nodes.policy_node", "--ros-args", *ros_args])
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("policy_node: error: bad ROS arguments: "), result.stderr
    assert expected in lines[0] and "/project/src" not in lines[0]


def test_a_params_file_with_whole_numbers_for_decimal_parameters_starts(tmp_path):
    params = tmp_path / "policy.yaml"
    params.write_text("policy_node:\n  ros__parameters:\n    model_path: ''\n    sigma: 3\n    input_timeout_s: 2\n")
    proc = subprocess.Popen([PYTHON, *node_cmd("policy_node", "goal_tolerance_m:=1"), "--params-file", str(params)],
                            env=ros_env(random_domain()), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = ""
        for line in proc.stdout:
            if "greedy SLM policy" in line or "error" in line:
                break
        assert "greedy SLM policy" in line, line
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=STARTUP_TIMEOUT_S)
        assert proc.returncode == 0 and "Traceback" not in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# --- parameters ----------------------------------------------------------------------------------

def test_whole_numbers_are_taken_for_decimal_parameters_and_ranges_still_hold(context):
    from rlslm_ros.nodes.policy_node import PolicyNode

    node = PolicyNode(context=context, parameter_overrides=[Parameter("model_path", value=""),
                                                            Parameter("sigma", value=3)])
    try:
        assert node.params["sigma"] == 3.0 and node.get_parameter("sigma").type_ == Parameter.Type.DOUBLE
        result = node.set_parameters([Parameter("sigma", value=1)])[0]  # ros2 param set /policy_node sigma 1
        assert result.successful, result.reason
        assert node.get_parameter("sigma").value == 1.0 and isinstance(node.params["sigma"], float)
        result = node.set_parameters([Parameter("sigma", value=100)])[0]
        assert not result.successful and "sigma out of range" in result.reason  # rclpy checks the range of the double
        result = node.set_parameters([Parameter("lookahead_steps", value=2.0)])[0]  # not the other way round
        assert not result.successful
    finally:
        node.destroy_node()


def test_read_only_parameters_are_settable_while_unconfigured_and_re_read_at_configure(context):
    from rlslm_ros.nodes.policy_node import PolicyLifecycleNode

    node = PolicyLifecycleNode(context=context, parameter_overrides=[
        Parameter("model_path", value="/nonexistent/model.zip")])
    try:
        assert "read-only once configured" in node.describe_parameter("model_path").description
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE  # the bad model_path
        # no restart: fix it while unconfigured, configure again (Nav2's lifecycle nodes do the same)
        assert node.set_parameters([Parameter("model_path", value="")])[0].successful
        assert node.set_parameters([Parameter("frame_id", value="world")])[0].successful
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.model_policy is None and node.frame_id == "world"  # the greedy policy, the new frame
        refused = node.set_parameters([Parameter("model_path", value="/other.zip")])[0]
        assert not refused.successful and "read-only while the node is configured" in refused.reason
        assert node.set_parameters([Parameter("sigma", value=2)])[0].successful  # ordinary ones stay settable
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert node.set_parameters([Parameter("frame_id", value="map")])[0].successful
    finally:
        node.destroy_node()


def test_a_plain_node_keeps_its_read_only_parameters(context):
    from rlslm_ros.nodes.comfort_field_node import ComfortFieldNode

    node = ComfortFieldNode(context=context)
    try:
        assert node.describe_parameter("frame_id").read_only
        assert not node.set_parameters([Parameter("frame_id", value="world")])[0].successful
    finally:
        node.destroy_node()


# --- bags say Jazzy --------------------------------------------------------------------------------

def _channel_metadata(mcap_bytes: bytes) -> list[dict[str, str]]:
    """The metadata map of every Channel record (opcode 0x04) in an MCAP file's summary and data."""
    import struct

    out, offset = [], 8  # magic
    while offset + 9 <= len(mcap_bytes):
        op, length = mcap_bytes[offset], struct.unpack_from("<Q", mcap_bytes, offset + 1)[0]
        body = mcap_bytes[offset + 9:offset + 9 + length]
        offset += 9 + length
        if op == 0x04:
            pos = 4  # channel id, schema id
            for _ in range(2):  # topic, message encoding
                size = struct.unpack_from("<I", body, pos)[0]
                pos += 4 + size
            end = pos + 4 + struct.unpack_from("<I", body, pos)[0]
            pos += 4
            entries = {}
            while pos < end:
                key_len = struct.unpack_from("<I", body, pos)[0]
                key = body[pos + 4:pos + 4 + key_len].decode()
                pos += 4 + key_len
                value_len = struct.unpack_from("<I", body, pos)[0]
                entries[key] = body[pos + 4:pos + 4 + value_len].decode()
                pos += 4 + value_len
            out.append(entries)
        elif op == 0x06:  # a chunk: its records (the channels among them) are inside, uncompressed here
            records_start = 8 + 8 + 8 + 4  # start, end, uncompressed size, crc
            compression_len = struct.unpack_from("<I", body, records_start)[0]
            records = body[records_start + 4 + compression_len + 8:]
            out += _channel_metadata(b"\x00" * 8 + records)
    return out


def _check_jazzy_bag(bag):
    from ruamel.yaml import YAML

    info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy" and info["version"] == 9
    for entry in info["topics_with_message_count"]:
        for profile in entry["topic_metadata"]["offered_qos_profiles"]:
            for duration in ("deadline", "lifespan", "liveliness_lease_duration"):
                assert profile[duration] == JAZZY_INFINITE, (bag, entry["topic_metadata"]["name"], duration)
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    files = sorted(bag.glob("*.mcap"))
    assert files
    for path in files:
        data = path.read_bytes()
        channels = _channel_metadata(data)
        assert channels and all(c.get("topic_type_hash", "").startswith("RIHS01_") for c in channels), path
        assert all("offered_qos_profiles" in c for c in channels)
        assert b"ros_distro: jazzy" in data  # the metadata embedded in the file


def test_written_bags_and_the_committed_test_bags_say_jazzy(tmp_path):
    from rlslm_ros.bag.bagio import TYPESTORE, RawMessage, read_bag, write_bag

    msg = TYPESTORE.types["std_msgs/msg/String"](data="hello")
    data = bytes(TYPESTORE.serialize_cdr(msg, "std_msgs/msg/String"))
    bag = write_bag(tmp_path / "bag", [RawMessage("/chatter", "std_msgs/msg/String", 10, data)])
    _check_jazzy_bag(bag)
    assert [m.data for m in read_bag(bag)] == [data]
    for committed in sorted(p for p in BAGS.iterdir() if p.is_dir() and (p / "metadata.yaml").is_file()):
        _check_jazzy_bag(committed)
        assert FOXY_INFINITE["sec"] != JAZZY_INFINITE["sec"]


def test_a_shutdown_that_races_the_signal_handlers_is_a_clean_stop(monkeypatch):
    """Ctrl-C's handler can shut the context down between ``try_shutdown``'s check and its own
    shutdown; the node then stopped as asked, and the exit is 0, not a traceback."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from rclpy.node import Node

    from rlslm_ros.ros import node_params

    def spin(node):
        rclpy.shutdown()  # what the signal handler does
        raise KeyboardInterrupt

    def racing_try_shutdown(**_):  # its check passed just before the handler's shutdown
        raise rclpy_implementation.RCLError("rcl_shutdown already called on the given context")

    monkeypatch.setattr(rclpy, "spin", spin)
    monkeypatch.setattr(rclpy, "try_shutdown", racing_try_shutdown)
    assert node_params.run_node(lambda: Node("racing_stop"), "racing_stop", ["racing_stop"]) == 0
