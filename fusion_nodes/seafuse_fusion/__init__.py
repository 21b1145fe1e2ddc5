"""SeaFuse fusion: cross-modal matcher, RCF-Free BEV detector and ICP aligner.

Algorithm cores (subpackages other than `nodes`) are plain Python/NumPy/PyTorch and never import
rclpy; the ROS 2 wrappers live in `seafuse_fusion.nodes`.
"""
