"""Tests of planar."""
