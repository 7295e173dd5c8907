"""Reading a serialised ``geometry_msgs/PoseArray`` straight into numpy (no rclpy objects).

Deserialising a PoseArray in rclpy builds three Python objects per pose; at 500 Hz with 50
persons that alone costs a node about a third of a core, for messages that are mostly
overwritten before they are used. The nodes therefore subscribe to ``persons`` with
``raw=True`` and decode the bytes here: the CDR layout of a PoseArray is fixed, so the poses
are one strided float64 block.

Layout (OMG CDR, XCDR1, as Fast DDS and Cyclone DDS write ROS 2 messages): a 4-byte
encapsulation header (``00 01`` little endian, ``00 00`` big endian, then 2 option bytes),
then, aligned relative to the byte after it: ``stamp.sec`` int32, ``stamp.nanosec`` uint32,
``frame_id`` (uint32 length including the NUL, the bytes, the NUL), the uint32 pose count,
and, aligned to 8, 7 float64 per pose (position x, y, z; orientation x, y, z, w).

Any other encapsulation (e.g. XCDR2) is not decoded here: :func:`decode_pose_array` returns
None and the caller falls back to rclpy's deserialisation, so no valid message is lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RawPoseArray", "decode_pose_array", "FLOATS_PER_POSE"]

ENCAPSULATION_BYTES = 4
CDR_BIG_ENDIAN = b"\x00\x00"
CDR_LITTLE_ENDIAN = b"\x00\x01"
# A Pose is position (x, y, z) and orientation (x, y, z, w), all float64.
FLOATS_PER_POSE = 7
FLOAT64_BYTES = 8
UINT32_BYTES = 4


@dataclass(frozen=True)
class RawPoseArray:
    """A decoded PoseArray.

    :param frame_id: ``header.frame_id``
    :param stamp_ns: ``header.stamp`` in nanoseconds
    :param poses: shape (n, 7): position x, y, z (m), orientation x, y, z, w
    """

    frame_id: str
    stamp_ns: int
    poses: np.ndarray


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


def decode_pose_array(data: bytes, max_poses: int | None = None) -> RawPoseArray | None:
    """Decode a serialised PoseArray.

    :param data: the CDR bytes as a ``raw=True`` subscription delivers them
    :param max_poses: with more poses than this, ``poses`` comes back empty with shape
        (count, 0), so a huge message is refused without being read
    :return: the message, or None when its encapsulation is not plain XCDR1 (decode it with rclpy)
    :raises ValueError: when the bytes are shorter than the layout they declare (corrupt)
    """
    buf = memoryview(data)
    kind = bytes(buf[:2])
    if kind == CDR_LITTLE_ENDIAN:
        order = "<"
    elif kind == CDR_BIG_ENDIAN:
        order = ">"
    else:
        return None
    body = buf[ENCAPSULATION_BYTES:]
    u32 = np.dtype(order + "u4")
    if len(body) < 3 * UINT32_BYTES:
        raise ValueError(f"a PoseArray needs at least {3 * UINT32_BYTES} bytes after the header, got {len(body)}")
    sec = int(np.frombuffer(body, dtype=np.dtype(order + "i4"), count=1, offset=0)[0])
    nanosec = int(np.frombuffer(body, dtype=u32, count=1, offset=UINT32_BYTES)[0])
    name_len = int(np.frombuffer(body, dtype=u32, count=1, offset=2 * UINT32_BYTES)[0])
    name_start = 3 * UINT32_BYTES
    count_at = _align(name_start + name_len, UINT32_BYTES)
    if count_at + UINT32_BYTES > len(body):
        raise ValueError(f"frame_id of {name_len} bytes runs past the end of the message ({len(body)} bytes)")
    # The length counts the terminating NUL; an empty string may be written with length 0 or 1.
    frame_id = bytes(body[name_start:name_start + max(name_len - 1, 0)]).decode("utf-8", errors="replace")
    count = int(np.frombuffer(body, dtype=u32, count=1, offset=count_at)[0])
    stamp_ns = sec * 1_000_000_000 + nanosec
    if max_poses is not None and count > max_poses:
        return RawPoseArray(frame_id, stamp_ns, np.zeros((count, 0)))
    poses_at = _align(count_at + UINT32_BYTES, FLOAT64_BYTES) if count else count_at + UINT32_BYTES
    needed = poses_at + count * FLOATS_PER_POSE * FLOAT64_BYTES
    if needed > len(body):
        raise ValueError(f"{count} poses need {needed} bytes, the message has {len(body)}")
    poses = np.frombuffer(body, dtype=np.dtype(order + "f8"), count=count * FLOATS_PER_POSE, offset=poses_at)
    return RawPoseArray(frame_id, stamp_ns, poses.reshape(count, FLOATS_PER_POSE).astype(np.float64))
