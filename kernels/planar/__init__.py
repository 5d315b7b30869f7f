"""Planar kernels: shapes, 3R arms, contact kinematics, collisions, rollout, energy."""
