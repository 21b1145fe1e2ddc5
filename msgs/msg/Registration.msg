# Result of one point cloud registration: T maps points of the source frame into the target frame,
# p_target = T * p_source (4x4 homogeneous, metres).
# header.stamp : stamp of the source cloud. header.frame_id : the target frame.
std_msgs/Header header
string source_frame
string target_frame
# 4x4 row-major rigid transform, metres (rotation block orthonormal).
float64[16] transform
# 6x6 row-major covariance of the pose estimate, order (x, y, z, roll, pitch, yaw):
# m^2, m*rad, rad^2; the inverse of the Gauss-Newton Hessian scaled by the residual variance.
float64[36] covariance
# Fraction in [0, 1] of (down-sampled) source points that have a target point within
# max_correspondence_distance after alignment.
float32 fitness
# RMS distance of those inlier correspondences, metres.
float32 inlier_rmse
# Inlier threshold used for fitness and RMSE, metres.
float32 max_correspondence_distance
uint32 iterations
bool converged
# True when the Hessian is ill-conditioned: some directions were not constrained by the data.
bool degenerate
# Eigenvalues of the 6x6 Hessian, ascending (unitless ratio of smallest to largest reveals degeneracy).
float64[6] hessian_eigenvalues
# Wall time spent on this registration, seconds.
float32 runtime_s
