"""Rigid motions: SE(2) and SE(3) poses, rotations, interpolation."""
