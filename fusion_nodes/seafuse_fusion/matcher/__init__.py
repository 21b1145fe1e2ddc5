"""Cross-modal matcher core (paper 000 Sec. 3.4): keypoints + local descriptors, semantic descriptors,
candidate-restricted cross-attention, dual-softmax assignment, robust homography, PCK evaluation.

Plain PyTorch / NumPy / OpenCV; no ROS imports (the node lives in seafuse_fusion.nodes.matcher_node).
"""
