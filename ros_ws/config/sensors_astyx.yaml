# Sensor description of the Astyx HiRes2019 rig (as published in its calibration files, the same in every frame):
# base_link is the radar frame. Published on /tf_static by the sensor tf node of suite_astyx.yaml; an imported
# bag carries the same in its own sensors.yaml (seafuse bag import astyx).
frames:
  camera:
    frame_id: camera_optical
    base_link_to_sensor:
    - [0.015721251542359097, 0.0388038506130491, 0.9991231397751291, -0.04286578070231163]
    - [-0.9983693562813132, -0.054233366081888695, 0.0178156951919443, -0.0019011493702534147]
    - [0.054877145205922295, -0.9977740503554758, 0.0378879601312635, 0.011313703630010682]
    - [0.0, 0.0, 0.0, 1.0]
    intrinsics:
      width: 2048
      height: 618
      k:
      - [1817.98103, 0.0, 1040.27484]
      - [0.0, 1816.83987, 319.497539]
      - [0.0, 0.0, 1.0]
  radar:
    frame_id: radar
    base_link_to_sensor:
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
