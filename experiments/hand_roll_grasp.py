"""The grasp of examples/hand-sphere-roll.toml: three flexed fingers of
examples/robots/panda-hand.urdf around a small sphere below the palm.

``python -m experiments.hand_roll_grasp [-o DIR]`` writes ``report.md`` to ``DIR``
(default ``experiments/results/hand_roll_grasp/``): the joints, the sphere's centre and
the three contacts' chart coordinates that the example is written from.

Why flexed: an Allegro finger's joint0 turns about the finger's own axis when the
finger is straight (the grasps of experiments/hand_grasp_study.py, joints near 0.1
rad), so a straight finger cannot move its tip sideways, and the fingertips cannot roll
the object about the palm normal. With every flexion joint at FLEX, the fingertip sits
inward of joint0's axis and joint0 swings it sideways.

The arm is at the hand examples' q_init (the palm level, 0.44 m up, normal down), every
finger's joint0 at JOINT0 and its three flexion joints at FLEX. The three fingertip
centres then lie on a level circle about the palm axis; the sphere of RADIUS is centred
on that axis, ``RADIUS + TIP_RADIUS`` from each centre, above their plane (so the
contacts are below the sphere's equator and the fingers' pushes hold it up). The
contacts are the chart-0 coordinates ``[u, v]`` of MODEL.md §3.2 of the directions from
the sphere's centre to the fingertip centres (the sphere unturned).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from kernels.spatial import robot_tree
from reconfig.robots.tree_arrays import tree_arrays, tree_structure
from reconfig.robots.urdf_tree import load_robot_tree

jax.config.update("jax_enable_x64", True)

URDF = Path(__file__).resolve().parent.parent / "examples" / "robots" / "panda-hand.urdf"
OUT = Path(__file__).resolve().parent / "results" / "hand_roll_grasp"
ARM = [0.0, -0.297264, 0.0, -2.37573, 0.0, 2.078466, 0.0]  # the hand examples' q_init
JOINT0, FLEX = -0.177, 0.2  # rad
RADIUS, TIP_RADIUS = 0.02, 0.012  # m


def grasp() -> dict:
    """The joints, the sphere's centre and the contacts (see the module docstring)."""
    tree = load_robot_tree(URDF)
    q = np.array(ARM + [JOINT0, FLEX, FLEX, FLEX] * 3)
    base = jnp.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    poses = np.asarray(
        robot_tree.link_poses(tree_structure(tree), tree_arrays(tree, jnp.float64), base, q)
    )
    tips = np.stack([poses[tree.link_index(f"f{k}_tip")][:3, 3] for k in (1, 2, 3)])
    palm_normal = poses[tree.link_index("palm")][:3, 2]
    middle = tips.mean(axis=0)
    rho = float(np.linalg.norm(tips[0] - middle))
    height = float(np.sqrt((RADIUS + TIP_RADIUS) ** 2 - rho**2))
    centre = middle - height * palm_normal  # towards the palm
    directions = (tips - centre) / np.linalg.norm(tips - centre, axis=1, keepdims=True)
    contacts = np.stack(
        [np.arcsin(directions[:, 2]), np.arctan2(-directions[:, 1], directions[:, 0])], axis=1
    )
    return {
        "joint_names": list(tree.joint_names),
        "q": q,
        "centre": centre,
        "contacts": contacts,
        "tip_circle_radius": rho,
        "palm_normal": palm_normal,
    }


def report(g: dict) -> str:
    joints = ", ".join(f"{n} = {x:.6f}" for n, x in zip(g["joint_names"], g["q"], strict=True))
    lines = [
        "# The grasp of examples/hand-sphere-roll.toml",
        "",
        f"Sphere radius {RADIUS} m, fingertip radius {TIP_RADIUS} m; every finger's joint0 "
        f"{JOINT0} rad, its flexion joints {FLEX} rad.",
        "",
        f"- palm normal {np.round(g['palm_normal'], 6).tolist()}; fingertip centres on a "
        f"circle of radius {g['tip_circle_radius']:.6f} m about the palm axis",
        f"- sphere centre {np.round(g['centre'], 6).tolist()} m",
        *(f"- contact f{k + 1}: [{u:.9f}, {v:.9f}]" for k, (u, v) in enumerate(g["contacts"])),
        "",
        "q (rad):",
        "",
        f"    {joints}",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default=str(OUT), help="folder for report.md")
    args = parser.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    text = report(grasp())
    (out / "report.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
