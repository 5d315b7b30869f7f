"""Writes the example scenes' mesh obstacles (binary STL, m) next to this script.

``pillar.stl``: a regular octagonal prism, 0.08 m across its flats, 0.5 m tall, its base
centred on the mesh-frame origin (z from 0 to 0.5), a closed triangle mesh.

Run: ``python examples/meshes/make_meshes.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

PILLAR_ACROSS_FLATS = 0.08  # m
PILLAR_HEIGHT = 0.5  # m
PILLAR_SIDES = 8


def pillar() -> trimesh.Trimesh:
    """The octagonal prism standing on z = 0 (mesh frame), flats facing +-x and +-y."""
    circumradius = 0.5 * PILLAR_ACROSS_FLATS / np.cos(np.pi / PILLAR_SIDES)
    # trimesh's cylinder with 8 sections is the prism (centred, corners at multiples of
    # 45 deg); turn it by half a section so its flats face the axes, and stand it on z = 0.
    mesh = trimesh.creation.cylinder(
        radius=circumradius, height=PILLAR_HEIGHT, sections=PILLAR_SIDES
    )
    turn = trimesh.transformations.rotation_matrix(np.pi / PILLAR_SIDES, [0.0, 0.0, 1.0])
    mesh.apply_transform(turn)
    mesh.apply_translation([0.0, 0.0, 0.5 * PILLAR_HEIGHT])
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def main() -> None:
    here = Path(__file__).resolve().parent
    pillar().export(here / "pillar.stl", file_type="stl")


if __name__ == "__main__":
    main()
