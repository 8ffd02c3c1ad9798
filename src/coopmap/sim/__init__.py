"""The synthetic LiDAR data engine (issue 3).

Modules:
    assets: procedural triangle meshes of the 14 classes, unlabelled clutter and the hall.
    scene: the seeded scene sampler.
    lidar: rotating-LiDAR profiles and Embree ray casting.

Nothing heavy is imported here; import the submodule you need.
"""
