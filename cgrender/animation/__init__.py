"""Animation: quaternions, skeletons (FK), IK, skinning, BVH motion capture and keyframes.

Everything here evaluates a scene at a time t and hands the backends static data;
the backends know nothing about time.

Modules: :mod:`.quaternion` (rotations as (w, x, y, z) arrays), :mod:`.skeleton`
(hierarchy, forward kinematics, Euler joint limits, stick figures), :mod:`.ik` (CCD,
damped least squares, FABRIK), :mod:`.skinning` (linear blend and dual-quaternion
skinning, automatic weights), :mod:`.mocap` (BVH files), :mod:`.keyframes` and
:mod:`.rig` (scene-level animation).
"""
