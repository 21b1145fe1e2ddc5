# Progress of the incremental reconstruction trainer, published at about 1 Hz.
# header.stamp : time of the report. header.frame_id : the reconstruction (map) frame.
std_msgs/Header header
# Optimisation steps done since start (or since the last reset).
uint64 iteration
# Keyframes in the training buffer, and frames received / rejected (blur, noise, no pose).
uint32 num_keyframes
uint32 frames_received
uint32 frames_rejected
# Training throughput over the last report interval, rays per second.
float32 rays_per_second
# PSNR of the last training batch and of the held-out view, dB (NaN when not yet evaluated).
float32 train_psnr
float32 heldout_psnr
# Names and values of the loss terms of the last step (e.g. "rgb", "depth", "eikonal"), unitless.
string[] loss_names
float32[] loss_values
# Mean absolute depth error of the held-out view vs LiDAR / ground truth, metres (NaN when unknown).
float32 heldout_depth_error_m
# Resident memory of the process and bytes held by the keyframe buffer, bytes.
uint64 rss_bytes
uint64 buffer_bytes
# Current faults of the trainer as "name: message", e.g. "checkpoint: checkpoint not written (the
# previous one is kept): [Errno 28] No space left on device"; empty when none.
string[] faults
