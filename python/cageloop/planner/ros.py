"""Poses in the shapes of ROS messages, as plain dicts (no ROS import).

A plan's grasps carry their poses as ``geometry_msgs/PoseStamped``
(``{"header": {"frame_id"}, "pose": {"position": {x, y, z}, "orientation":
{x, y, z, w}}}``), the object frame as ``geometry_msgs/TransformStamped``
and the approach as a ``geometry_msgs/Vector3``, so that a ROS node copies
the fields into its messages with no arithmetic. Positions are metres;
orientations are unit quaternions (x, y, z, w) with w ≥ 0, from
:class:`scipy.spatial.transform.Rotation`.

The pose is that of the tool centre point (TCP): the hand frame of
:mod:`cageloop.planner.gripper` (x = Dir1, out of the back of the palm, away from
the object; y = Dir2; z = the loop's normal) translated by the profile's
``tcp_offset`` (metres, in the hand frame), its axes those of the hand
frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: digits the JSON keeps: positions to 0.1 µm (as the plan's matrices),
#: quaternion components to 1e-9
POSITION_DIGITS = 7
QUATERNION_DIGITS = 9
#: child_frame_id of the object's transform: the input's (scaled) frame
OBJECT_FRAME = "object"


def quaternion(rotation) -> np.ndarray:
    """(x, y, z, w) of the rotation matrix `rotation` (3, 3), unit, w ≥ 0."""
    q = Rotation.from_matrix(np.asarray(rotation, float)).as_quat()
    return -q if q[3] < 0 else q


def tcp_pose(pose, tcp_offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4): the hand frame `pose` translated by `tcp_offset` (3,), metres
    in the hand frame; the rotation is the pose's."""
    out = np.array(pose, dtype=float)
    out[:3, 3] = out[:3, 3] + out[:3, :3] @ np.asarray(tcp_offset, float)
    return out


def vector3(v) -> dict:
    """``geometry_msgs/Vector3`` (or Point) of (3,)."""
    x, y, z = (round(float(a), POSITION_DIGITS) + 0.0 for a in v)  # + 0.0: no -0.0
    return {"x": x, "y": y, "z": z}


def orientation(rotation) -> dict:
    """``geometry_msgs/Quaternion`` of a rotation matrix (3, 3)."""
    x, y, z, w = (round(float(a), QUATERNION_DIGITS) + 0.0 for a in quaternion(rotation))
    return {"x": x, "y": y, "z": z, "w": w}


def pose_message(matrix) -> dict:
    """``geometry_msgs/Pose`` of a rigid transform (4, 4)."""
    m = np.asarray(matrix, float)
    return {"position": vector3(m[:3, 3]), "orientation": orientation(m[:3, :3])}


def pose_stamped(pose, frame_id: str, tcp_offset=(0.0, 0.0, 0.0)) -> dict:
    """``geometry_msgs/PoseStamped`` of the TCP of the hand frame `pose`
    (4, 4) in the frame named `frame_id` (:func:`tcp_pose`)."""
    return {"header": {"frame_id": frame_id}, "pose": pose_message(tcp_pose(pose, tcp_offset))}


def transform_stamped(matrix, frame_id: str, child_frame_id: str = OBJECT_FRAME) -> dict:
    """``geometry_msgs/TransformStamped``: the frame `child_frame_id` placed
    by `matrix` (4, 4) in the frame `frame_id`."""
    m = np.asarray(matrix, float)
    return {"header": {"frame_id": frame_id}, "child_frame_id": child_frame_id,
            "transform": {"translation": vector3(m[:3, 3]), "rotation": orientation(m[:3, :3])}}


def transform_matrix(stamped: dict) -> np.ndarray:
    """(4, 4) of a TransformStamped dict (:func:`transform_stamped`)."""
    t = stamped["transform"]
    out = np.eye(4)
    q = t["rotation"]
    out[:3, :3] = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    out[:3, 3] = [t["translation"][k] for k in "xyz"]
    return out


def restamp(grasp: dict, frame_id: str) -> None:
    """Recompute a plan document's grasp dict's ``pose_stamped``,
    ``pregrasp_pose_stamped`` and ``approach_vector`` from its ``pose``,
    ``pregrasp_pose``, ``approach`` and ``tcp_offset``, headed `frame_id`
    (in place; a grasp of an older schema, without them, is left as it is)."""
    if "pose_stamped" not in grasp:
        return
    offset = grasp.get("tcp_offset", (0.0, 0.0, 0.0))
    grasp["pose_stamped"] = pose_stamped(grasp["pose"], frame_id, offset)
    grasp["pregrasp_pose_stamped"] = pose_stamped(grasp["pregrasp_pose"], frame_id, offset)
    grasp["approach_vector"] = vector3(grasp["approach"]["direction"])
