"""SeaFuse incremental NeRF/SDF reconstruction.

Algorithm cores (everything but `nodes`) are plain Python/PyTorch and never import rclpy; the ROS 2
trainer node lives in `seafuse_recon.nodes`.
"""
