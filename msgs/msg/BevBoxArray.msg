# All boxes detected in one radar + camera frame.
# header.stamp : stamp of the camera image of the pair. header.frame_id : frame of the boxes.
std_msgs/Header header
seafuse_msgs/BevBox[] boxes
# True when the frame had no usable radar points and the boxes come from the camera branch only.
bool camera_only
