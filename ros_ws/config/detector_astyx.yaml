# The detector node on the Astyx HiRes2019 rig (automotive 4D radar + front camera): layer it over
# detector.yaml. The network was trained on Astyx frames 0-239 and carries the data set's licence,
# CC BY-NC-SA 4.0: research and evaluation only (fusion_nodes/seafuse_fusion/detector/checkpoints/astyx_cc-by-nc-sa-4.0/).
bev_detector:
  ros__parameters:
    checkpoint: astyx_cc-by-nc-sa-4.0/rcf_free_astyx.pt   # relative to the shipped checkpoints folder
    radar_refine: false       # the refinement is for buoys; the Astyx network has none to refine
    threads: 1                # 1 beats 2 beside the camera and radar feeds (docs/detector.md, Real data)
    image_transport: compressed   # the published JPEG (3.8 MB raw frames lose fragments over best-effort UDP)
