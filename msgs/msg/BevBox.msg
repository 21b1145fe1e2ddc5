# One 3D object box detected in bird's-eye view.
# Frame: the BevBoxArray header frame (a REP-103 body frame: x forward, y left, z up, metres).
# Centre of the box, metres.
geometry_msgs/Point center
# Box extent along its own axes: x = length, y = width, z = height, metres.
geometry_msgs/Vector3 size
# Heading of the box length axis about +z, radians, counter-clockwise from +x, in (-pi, pi].
float32 yaw
# Ground-plane velocity of the object, m/s, in the header frame (zero when unknown).
geometry_msgs/Vector3 velocity
# Class index into the detector's label list and its human-readable label (e.g. "boat").
uint16 class_id
string label
# Detection confidence in [0, 1] (objectness times class probability).
float32 score
