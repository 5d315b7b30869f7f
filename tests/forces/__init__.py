"""Tests of forces."""
