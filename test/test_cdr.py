"""The raw PoseArray reader (rlslm_ros.ros.cdr + conversions.persons_from_raw) against rclpy's
own deserialisation and the per-pose reader, on arbitrary and hostile messages."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from rlslm_ros.ros import conversions as conv
from rlslm_ros.ros.cdr import decode_pose_array

FRAMES = st.sampled_from(["map", "/map", "", "odom", "m", "a_very_long_frame_name_to_shift_alignment", "ma", "map1"])
FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e12, -1e12, 1e6, 1e-3, 5e-4, 1e300, 1.7e308]),
    st.floats(-20.0, 20.0),
)
POSE = st.tuples(*([FLOATS] * 7))


def pose_array(frame_id, rows, sec=12, nanosec=345):
    return PoseArray(
        header=Header(frame_id=frame_id, stamp=conv.time_to_msg(sec + nanosec * 1e-9)),
        poses=[Pose(position=Point(x=r[0], y=r[1], z=r[2]), orientation=Quaternion(x=r[3], y=r[4], z=r[5], w=r[6]))
               for r in rows],
    )


@settings(max_examples=300, deadline=None)
@given(FRAMES, st.lists(POSE, max_size=6), st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))
def test_decoding_matches_rclpy(frame_id, rows, sec, nanosec):
    msg = pose_array(frame_id, rows)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    raw = decode_pose_array(serialize_message(msg))
    back = deserialize_message(serialize_message(msg), PoseArray)
    assert raw.frame_id == back.header.frame_id and raw.stamp_ns == sec * 10**9 + nanosec
    expected = np.array([[p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                          p.orientation.z, p.orientation.w] for p in back.poses]).reshape(-1, 7)
    np.testing.assert_array_equal(raw.poses, expected)  # bit for bit, NaN in the same places


@settings(max_examples=300, deadline=None)
@given(FRAMES, st.lists(POSE, max_size=6))
def test_persons_from_raw_accepts_and_rejects_as_the_per_pose_reader(frame_id, rows):
    msg = pose_array(frame_id, rows)
    slow = conv.persons_from_pose_array(msg, "map", max_persons=4)
    fast = conv.persons_from_raw(decode_pose_array(serialize_message(msg), max_poses=4), "map", max_persons=4)
    assert fast.ok == slow.ok and fast.reason == slow.reason
    if slow.ok:
        np.testing.assert_allclose(fast.value, slow.value, rtol=0, atol=1e-12)
        assert np.all(np.isfinite(fast.value)) and np.all(fast.value[:, 2] > -math.pi)


def test_hand_made_persons_and_a_known_reason():
    persons = np.array([[1.0, 2.0, 0.5], [3.0, -4.0, -math.pi / 2], [0.0, 0.0, math.pi]])
    raw = decode_pose_array(serialize_message(conv.persons_to_pose_array(persons, "map")))
    got = conv.persons_from_raw(raw, "map")
    assert got.ok and np.allclose(got.value, persons, atol=1e-12)
    bad = pose_array("map", [(1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0), (1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0)])
    got = conv.persons_from_raw(decode_pose_array(serialize_message(bad)), "map")
    assert not got.ok and got.reason == "person 1: quaternion norm 0 is ~zero: no orientation"
    empty = conv.persons_from_raw(decode_pose_array(serialize_message(pose_array("map", []))), "map")
    assert empty.ok and empty.value.shape == (0, 3)


def test_big_endian_truncated_and_foreign_encapsulations():
    persons = np.array([[1.0, 2.0, 0.5], [3.0, -4.0, 1.0]])
    data = serialize_message(conv.persons_to_pose_array(persons, "map"))
    assert data[:2] == b"\x00\x01"
    # the same message written big endian by hand: every field byte-swapped in place
    body = bytearray(data[4:])
    for offset in (0, 4, 8, 16):  # sec, nanosec, frame_id length, pose count
        body[offset:offset + 4] = body[offset:offset + 4][::-1]
    for k in range(2 * 7):
        at = 24 + 8 * k
        body[at:at + 8] = body[at:at + 8][::-1]
    big = decode_pose_array(b"\x00\x00\x00\x00" + bytes(body))
    assert big.frame_id == "map" and np.allclose(conv.persons_from_raw(big, "map").value, persons)
    with pytest.raises(ValueError, match="poses need"):
        decode_pose_array(data[:-9])
    with pytest.raises(ValueError):
        decode_pose_array(data[:10])
    assert decode_pose_array(b"\x00\x07\x00\x00" + data[4:]) is None  # XCDR2: left to rclpy
    huge = decode_pose_array(data, max_poses=1)
    assert not conv.persons_from_raw(huge, "map", max_persons=1).ok
