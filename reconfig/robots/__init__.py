"""Robots read from URDF: kinematic trees whose links carry one or more fingertips."""
