"""Spatial kernels: surfaces, Montana's contact kinematics, DH arms, distances, rollout, energy."""
