# Homography mapping pixels of image 0 (camera) to image 1 (LiDAR ambient): p1 ~ H * p0.
# header.stamp / frame_id : those of image 0. frame_id_1 names image 1's frame.
std_msgs/Header header
builtin_interfaces/Time stamp_1
string frame_id_1

uint8 STATUS_OK = 0
# Fewer matches than the minimum needed for a reliable fit.
uint8 STATUS_TOO_FEW_MATCHES = 1
# A fit was found but is degenerate (near-singular, flipped, or extreme scale).
uint8 STATUS_DEGENERATE = 2
# No fit could be attempted (e.g. the input pair was rejected).
uint8 STATUS_FAILED = 3
# Image 1 is a panorama (a spinning LiDAR's rings x columns): no homography maps image 0 into it, h is all
# zeros; the Correspondences message of the same stamp carries the mapping (panorama pixels).
uint8 STATUS_PANORAMA = 4
uint8 status

# 3x3 row-major homography, unitless (pixel to pixel), normalised so that h[8] = 1 when status is OK.
float64[9] h
# h is a full 8-DOF homography where the matcher's final stage kept one (the dense score rose, no guided
# inlier was lost, not degenerate), else a 4-DOF similarity (rotation, scale, shift: h[6] = h[7] = 0);
# the matcher's /diagnostics says which (last_model) and counts the degenerate 8-DOF fits it refused.
# Number of matches given to the robust estimator and number of inliers among them.
# Both are 0 for a dense-search fit (matching.search "dense", polish off): a similarity found by
# dense descriptor correlation and ranked by a dense image score, with no point matches behind it.
# For a polished fit (matching.polish.enabled, the node default) h comes from a search on the dense
# score, not from the matches: num_matches counts the guided mutual-nearest descriptor matches on
# image 1 aligned by h, num_inliers those within matching.homography.similarity_threshold_px of h.
uint32 num_matches
uint32 num_inliers
# num_inliers / num_matches, in [0, 1] (0 when num_matches is 0).
float32 inlier_ratio
# RMS reprojection error of the inliers in image 1, pixels; NaN when there are no inliers.
float32 reprojection_rmse_px
