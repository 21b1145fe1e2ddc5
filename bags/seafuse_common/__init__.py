"""SeaFuse common helpers without ROS: typed config dataclasses and profiles, output paths, stamp
pairing, image decoding, rigid transforms, the rig's sensors.yaml and the diagnostics counters.

Every other SeaFuse package may import it; it imports none of them and no ROS module.
"""

__version__ = "0.1.0"
