"""RCF-Free weak-calibration radar-camera BEV detector (paper 003): core, no rclpy.

`RCFFree` (model.py) maps an RGB image and a BEV-Point radar raster to rotated BEV boxes;
`Detector` (infer.py) wraps a checkpoint into numpy-in / dataclass-out inference.
"""

from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.types import Boxes, Detections

__all__ = ["Boxes", "Detections", "DetectorConfig"]
