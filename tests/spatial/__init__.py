"""Tests of spatial."""
