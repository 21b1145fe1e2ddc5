"""Publisher process for test_msgs_dds: publishes one populated instance of every seafuse_msgs
type on /test/<Type> until killed. Kept free of pytest so it runs as a plain child process."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from seafuse_msgs.msg import (
    BevBox,
    BevBoxArray,
    Correspondences,
    Homography,
    ProcessedAck,
    ReconStatus,
    Registration,
)


def samples():
    corr = Correspondences(keypoints_0=[1.0, 2.0, 3.0, 4.0], keypoints_1=[5.0, 6.0, 7.0, 8.0])
    corr.scores = [0.9, 0.25]
    corr.inliers = [True, False]
    corr.frame_id_1 = "os_lidar"
    corr.width_0, corr.height_0, corr.width_1, corr.height_1 = 640, 480, 1024, 128
    hom = Homography(status=Homography.STATUS_DEGENERATE, num_matches=12, num_inliers=9, inlier_ratio=0.75)
    hom.h = [1.0, 0.0, 3.0, 0.0, 1.0, 4.0, 0.0, 0.0, 1.0]
    hom.reprojection_rmse_px = 1.5
    box = BevBox(yaw=0.5, class_id=2, label="buoy", score=0.8)
    box.center.x, box.size.x, box.velocity.y = 10.0, 4.0, -1.0
    boxes = BevBoxArray(boxes=[box, BevBox(label="boat")], camera_only=True)
    reg = Registration(source_frame="nerf", target_frame="map", fitness=0.97, iterations=7, converged=True)
    reg.transform = [float(i) for i in range(16)]
    reg.covariance = [0.01 * i for i in range(36)]
    reg.degenerate = True
    reg.hessian_eigenvalues = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    status = ReconStatus(iteration=123456789, num_keyframes=42, heldout_psnr=25.5)
    status.loss_names = ["rgb", "eikonal"]
    status.loss_values = [0.01, 0.002]
    status.rss_bytes = 3 * 1024**3
    status.faults = ["checkpoint: checkpoint not written: [Errno 28] No space left on device", "export: gone"]
    ack = ProcessedAck(node="/x", topic="/camera/image", accepted=False)
    return {
        "Correspondences": corr,
        "Homography": hom,
        "BevBoxArray": boxes,
        "Registration": reg,
        "ReconStatus": status,
        "ProcessedAck": ack,
    }


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("seafuse_msgs_publisher")
    qos = QoSProfile(
        depth=10, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL
    )
    pubs = {}
    msgs = samples()
    for name, msg in msgs.items():
        pubs[name] = node.create_publisher(type(msg), f"/test/{name}", qos)

    def tick():
        for name, msg in msgs.items():
            pubs[name].publish(msg)

    node.create_timer(0.1, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
