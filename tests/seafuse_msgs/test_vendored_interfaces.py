"""tf2_msgs and vision_msgs as this ROS installation provides them (the vendored ros_ws/vendor copies
on the pip path, the system packages on a full install) are the upstream Jazzy types on the wire."""

from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_typestore


def endpoint_hash(node, msg_type, topic: str) -> str:
    node.create_publisher(msg_type, topic, 1)
    return str(node.get_publishers_info_by_topic(topic)[0].topic_type_hash)


@pytest.mark.parametrize("name", ["TFMessage", "TF2Error"])
def test_tf2_msgs_type_hash_is_the_upstream_jazzy_one(ros_node, name):
    import tf2_msgs.msg

    node, _ = ros_node
    upstream = get_typestore(Stores.ROS2_JAZZY).hash_rihs01(f"tf2_msgs/msg/{name}")
    assert endpoint_hash(node, getattr(tf2_msgs.msg, name), f"/hash_probe_{name.lower()}") == upstream


# The RIHS01 type hashes of upstream vision_msgs 4.1 (Jazzy), as ROS 2 bridges that speak vision_msgs
# without rosidl hard-code them. They cover Detection3D, Detection2D, the hypotheses and both boxes.
VISION_MSGS_JAZZY = {
    "Detection3DArray": "RIHS01_793f5eab9595ac1c0da07873cc859db42eae51f0ee76056db8562515d830e018",
    "Detection2DArray": "RIHS01_214274120007f4a683866481336b70310268cfa107aebe9d594a6acf75bda968",
    "Classification": "RIHS01_f74db28d0eaef3afb78f48bf2161cd709a1383a0309d3454383b25be11345143",
}


@pytest.mark.parametrize("name", sorted(VISION_MSGS_JAZZY))
def test_vision_msgs_type_hash_is_the_upstream_jazzy_one(ros_node, name):
    import vision_msgs.msg

    node, _ = ros_node
    assert endpoint_hash(node, getattr(vision_msgs.msg, name), f"/hash_probe_{name.lower()}") == VISION_MSGS_JAZZY[name]


def test_vision_msgs_detection3d_array_fields():
    """No typestore ships vision_msgs: the Jazzy (4.x) fields, checked by name and type."""
    from vision_msgs.msg import BoundingBox3D, Detection3D, Detection3DArray, ObjectHypothesis, ObjectHypothesisWithPose

    assert Detection3DArray.get_fields_and_field_types() == {
        "header": "std_msgs/Header", "detections": "sequence<vision_msgs/Detection3D>"}  # fmt: skip
    assert Detection3D.get_fields_and_field_types() == {
        "header": "std_msgs/Header", "results": "sequence<vision_msgs/ObjectHypothesisWithPose>",
        "bbox": "vision_msgs/BoundingBox3D", "id": "string"}  # fmt: skip
    assert ObjectHypothesisWithPose.get_fields_and_field_types() == {
        "hypothesis": "vision_msgs/ObjectHypothesis", "pose": "geometry_msgs/PoseWithCovariance"}  # fmt: skip
    assert ObjectHypothesis.get_fields_and_field_types() == {"class_id": "string", "score": "double"}
    assert BoundingBox3D.get_fields_and_field_types() == {
        "center": "geometry_msgs/Pose",
        "size": "geometry_msgs/Vector3",
    }
