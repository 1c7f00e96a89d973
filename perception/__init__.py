"""AprilTag (tag36h11) box-pose perception: camera images -> per-box pose estimates.

Entry point: ``namo_bt.perception.world_model.AprilTagWorldModel`` (see its module docstring). Modules:
``camera`` (intrinsics, T_wc of the base camera), ``tag_layout`` (where tags sit on box faces),
``detector`` (pupil-apriltags wrapper with input validation), ``box_pose`` (planar box fit from tags),
``fusion`` (per-box filter, outlier gating), ``errors`` (``PerceptionError``).
Kept import-light on purpose: importing the package does not load OpenCV or pupil-apriltags.
"""
