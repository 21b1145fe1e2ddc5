# Keypoint matches between a camera image and a LiDAR ambient (near-IR) image.
#
# header.stamp    : stamp of the camera image (image 0).
# header.frame_id : optical frame of the camera image (REP-103 optical: x right, y down, z forward).
# Pixel coordinates follow the OpenCV convention: origin at the centre of the top-left pixel,
# u to the right, v down, in pixels of the image as received (before any internal resizing).
std_msgs/Header header

# Image 1 (the LiDAR ambient image) stamp and frame.
builtin_interfaces/Time stamp_1
string frame_id_1

# Size of each image in pixels, so that consumers can normalise coordinates.
uint32 width_0
uint32 height_0
uint32 width_1
uint32 height_1

# N matches. Flattened [u0, v0, u0, v0, ...] (length 2N) in image 0 and [u1, v1, ...] in image 1, px.
float32[] keypoints_0
float32[] keypoints_1
# Per-match confidence in [0, 1] (the match's descriptor confidence; 1 for a panorama's), length N.
float32[] scores
# Per-match inlier flag of the published fit, length N. A panoramic image 1 (Homography STATUS_PANORAMA) is
# not matched: its correspondences are a grid of image-0 pixels projected into the panorama through the rig's
# camera (the matcher's panorama.* guess or sensors_file) at the range of the LiDAR scan (pixels without returns
# around them are left out; at infinite range without a scan), all flagged inliers.
bool[] inliers
