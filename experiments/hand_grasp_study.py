"""Tripod grasps of examples/robots/panda-hand.urdf, and whether its fingertips can follow
an object carried and turned (the numbers a hand scene is written from).

``python -m experiments.hand_grasp_study [-o DIR]`` writes ``results.json`` and
``report.md`` to ``DIR`` (default ``experiments/results/hand_grasp_study/``).

For each object (a sphere of radius 0.04 m, an ellipsoid of semi-axes (0.05, 0.04,
0.035) m, an upright cylinder of radius 0.035 m and length 0.12 m), centred at CENTRE
with the identity orientation, and the Panda's root link at BASE (on a table, z = 0):

1. Grasp. Three contacts at 120 degrees about the vertical, each given by chart-0
   coordinates ``[u, v]`` (MODEL.md §3.2; the sphere and ellipsoid a little below their
   equator, the cylinder on its lateral surface), fingertip ``f<k>_tip`` centred at
   ``point + TIP_RADIUS * normal``. The joints (and the contacts' common height and turn
   about the vertical) maximise the smallest joint margin (distance to the nearer URDF
   limit), by SLSQP, subject to: the three fingertip centres on their targets, every
   joint at least MARGIN inside its limits, the palm above the object with its normal
   within 18 degrees of straight down, and every collision capsule and the palm box at
   least CLEARANCE from the object (sampled points; the tip links carry no geometry).
2. Following. The object, the contacts fixed on it, is carried 0.1 m along x while it
   turns 60 degrees, about the world x axis (horizontal) in one run and about the world
   z axis (vertical) in another, in STEPS equal steps; each step is one
   ``kernels.spatial.robot_tree_ik.solve_tips`` from the last step's joints. Reported:
   the largest fingertip miss, the smallest joint margin, the smallest object clearance
   of the finger and palm bodies, over all steps.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize

from kernels.spatial import robot_tree, robot_tree_ik
from reconfig.robots.tree_arrays import tree_arrays, tree_structure
from reconfig.robots.urdf_tree import load_robot_tree

jax.config.update("jax_enable_x64", True)

URDF = Path(__file__).resolve().parent.parent / "examples" / "robots" / "panda-hand.urdf"
OUT = Path(__file__).resolve().parent / "results" / "hand_grasp_study"
BASE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # panda_link0 on the table
CENTRE = np.array([0.45, 0.0, 0.30])
TIPS = ("f1_tip", "f2_tip", "f3_tip")
TIP_RADIUS = 0.012
MARGIN = 0.15  # rad: every joint at least this inside its limits
CLEARANCE = 0.004  # m: finger and palm bodies from the object at the grasp
STEPS = 120
CARRY = np.array([0.1, 0.0, 0.0])
TURN = math.radians(60.0)
# Finger k (palm angle 0, 120, 240 degrees) meets the object at world azimuth
# gamma + AZIMUTH[k] when the flange points down (the palm's y axis is then the world's -y).
AZIMUTH = np.radians([0.0, -120.0, 120.0])
PALM_POINTS = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]])  # palm frame
CENTRING = 1e-3  # weight of the pull towards mid-range in the grasp search
SAMPLES = 9  # points per capsule axis in the clearance constraint
# A first guess of the finger joints [abduction, 3 flexions] (a planar search of the
# finger's plane): nearly straight fingers, the distal joint bent towards the object.
FINGER_GUESS = np.array([0.0, 0.07, 0.10, 0.13])
ARM_GUESS = np.array([0.0, -0.3, 0.0, -2.36, 0.0, 2.05, 0.0])  # flange down over CENTRE


# ----------------------------------------------------------------------------- objects


def sphere_chart(r):
    def point_normal(u, v):
        p = r * jnp.stack([jnp.cos(u) * jnp.cos(v), -jnp.cos(u) * jnp.sin(v), jnp.sin(u)])
        return p, p / r

    return point_normal


def ellipsoid_chart(a, b, c):
    axes = jnp.array([a, b, c])

    def point_normal(u, v):
        p = jnp.stack([a * jnp.cos(u) * jnp.cos(v), -b * jnp.cos(u) * jnp.sin(v), c * jnp.sin(u)])
        n = p / axes**2
        return p, n / jnp.linalg.norm(n)

    return point_normal


def cylinder_chart(r):
    def point_normal(u, v):
        n = jnp.stack([jnp.cos(u), jnp.sin(u), jnp.zeros_like(u)])
        return jnp.stack([r * jnp.cos(u), r * jnp.sin(u), v]), n

    return point_normal


def sphere_field(r):
    return lambda p: jnp.linalg.norm(p, axis=-1) - r


def ellipsoid_field(a, b, c):
    """A first-order signed distance (k - 1) k / |grad k|, k = |p / axes|: exact on the
    surface, close nearby; the report's clearances use the exact closest point."""
    axes = jnp.array([a, b, c])

    def field(p):
        k = jnp.linalg.norm(p / axes, axis=-1)
        grad = p / axes**2 / k[..., None]
        return (k - 1.0) / jnp.linalg.norm(grad, axis=-1)

    return field


def cylinder_field(r, length):
    def field(p):
        radial = jnp.linalg.norm(p[..., :2], axis=-1) - r
        axial = jnp.abs(p[..., 2]) - length / 2
        excess = jnp.stack([radial, axial], axis=-1)
        outside = jnp.linalg.norm(jnp.maximum(excess, 1e-12), axis=-1)
        return jnp.where(jnp.max(excess, axis=-1) > 0, outside, jnp.max(excess, axis=-1))

    return field


def ellipsoid_exact_distance(axes, p):
    """Signed distance of points p (..., 3) from the ellipsoid (closest point by Newton on
    the Lagrange multiplier, started outside)."""
    a2 = axes**2
    t = np.zeros(p.shape[:-1])
    for _ in range(100):
        g = np.sum(a2 * p**2 / (a2 + t[..., None]) ** 2, axis=-1) - 1.0
        dg = -2.0 * np.sum(a2 * p**2 / (a2 + t[..., None]) ** 3, axis=-1)
        t = np.maximum(t - g / dg, -np.min(a2) * 0.999)
    x = p * a2 / (a2 + t[..., None])
    level = np.sum((p / axes) ** 2, axis=-1) - 1.0
    return np.sign(level) * np.linalg.norm(p - x, axis=-1)


OBJECTS = {
    # name: (chart, field, exact field for the report, latitude parameter bounds)
    "sphere": dict(
        shape={"shape": "sphere", "radius": 0.04},
        chart=sphere_chart(0.04),
        field=sphere_field(0.04),
        exact=lambda p: np.linalg.norm(p, axis=-1) - 0.04,
        height=(math.radians(-30.0), math.radians(-3.0)),  # u: below the equator
    ),
    "ellipsoid": dict(
        shape={"shape": "ellipsoid", "semi_axes": [0.05, 0.04, 0.035]},
        chart=ellipsoid_chart(0.05, 0.04, 0.035),
        field=ellipsoid_field(0.05, 0.04, 0.035),
        exact=lambda p: ellipsoid_exact_distance(np.array([0.05, 0.04, 0.035]), p),
        height=(math.radians(-30.0), math.radians(-3.0)),
    ),
    "cylinder": dict(
        shape={"shape": "cylinder", "radius": 0.035, "length": 0.12},
        chart=cylinder_chart(0.035),
        field=cylinder_field(0.035, 0.12),
        exact=lambda p: np.asarray(cylinder_field(0.035, 0.12)(jnp.asarray(p))),
        height=(-0.035, 0.035),  # v: on the lateral surface, the fingertip off the rims
    ),
}


def contact_uv(name, height, gamma):
    """(3, 2) chart-0 coordinates of the three contacts: common height (u of the sphere
    and ellipsoid, v of the cylinder), azimuths gamma + AZIMUTH."""
    azimuth = gamma + jnp.asarray(AZIMUTH)
    if name == "cylinder":
        return jnp.stack([azimuth, jnp.full(3, height)], axis=1)
    return jnp.stack([jnp.full(3, height), -azimuth], axis=1)  # v = -azimuth (chart)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def quaternion(R):
    w = math.sqrt(max(0.0, 1.0 + np.trace(R))) / 2
    if w > 1e-6:
        return [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                (R[1, 0] - R[0, 1]) / (4 * w)]  # fmt: skip
    raise ValueError("turn of pi: not needed here")


# ------------------------------------------------------------------------------- robot


class Hand:
    def __init__(self, path=URDF, base=BASE):
        self.tree = load_robot_tree(path)
        self.structure = tree_structure(self.tree)
        self.arrays = tree_arrays(self.tree, jnp.float64)
        self.base = jnp.asarray(base, jnp.float64)
        self.lower = jnp.asarray(self.tree.lower)
        self.upper = jnp.asarray(self.tree.upper)
        self.tips = tuple(self.tree.link_index(n) for n in TIPS)
        self.palm = self.tree.link_index("palm")
        finger_links = {
            i for i, n in enumerate(self.tree.links) if n.startswith(("f1_", "f2_", "f3_"))
        }
        self.capsules = [c for c in self.tree.capsules if c.link in finger_links]
        s = np.linspace(0.0, 1.0, SAMPLES)
        self.capsule_links = np.array([c.link for c in self.capsules])
        self.capsule_points = jnp.asarray(
            np.stack([c.a + s[:, None] * (c.b - c.a) for c in self.capsules])
        )  # (C, S, 3) link frame
        self.capsule_radii = jnp.asarray([c.radius for c in self.capsules])
        (box,) = [b for b in self.tree.boxes if b.link == self.palm]
        g = np.linspace(-1.0, 1.0, 7)
        # the box's far face (away from the flange, towards the fingers), box frame
        face = np.array([[x, y, 1.0] for x in g for y in g]) * box.half_sizes
        self.palm_points = jnp.asarray(face @ box.origin[:3, :3].T + box.origin[:3, 3])
        self.solve = jax.jit(self._solve)
        self.solve_palm = jax.jit(self._solve_palm)

    def poses(self, q):
        return robot_tree.link_poses(self.structure, self.arrays, self.base, q)

    def tip_centres(self, q):
        P = self.poses(q)
        return jnp.stack([P[i, :3, 3] for i in self.tips])

    def body_points(self, q):
        """World sample points of the finger capsules (C, S, 3) and of the palm's far
        face (F, 3)."""
        P = self.poses(q)
        R, t = P[self.capsule_links, :3, :3], P[self.capsule_links, :3, 3]
        caps = jnp.einsum("cij,csj->csi", R, self.capsule_points) + t[:, None, :]
        palm = self.palm_points @ P[self.palm, :3, :3].T + P[self.palm, :3, 3]
        return caps, palm

    def margins(self, q):
        return jnp.minimum(q - self.lower, self.upper - q)

    def _solve(self, q0, targets):
        points = jnp.zeros((3, 3))
        return robot_tree_ik.solve_tips(
            self.structure, self.arrays, self.base, q0, self.tips, points, targets,
            self.lower, self.upper, iterations=30,
        )  # fmt: skip

    def _solve_palm(self, q0, targets):
        """The arm alone (the finger joints held at q0's by equal limits) placing three
        points of the palm, PALM_POINTS, at ``targets`` (3, 3): the palm's whole pose."""
        frozen = jnp.arange(q0.shape[0]) >= 7
        lower = jnp.where(frozen, q0, self.lower)
        upper = jnp.where(frozen, q0, self.upper)
        return robot_tree_ik.solve_tips(
            self.structure, self.arrays, self.base, q0, (self.palm,) * 3,
            jnp.asarray(PALM_POINTS), targets, lower, upper, iterations=30,
        )  # fmt: skip

    def palm_points_world(self, q):
        P = self.poses(q)[self.palm]
        return jnp.asarray(PALM_POINTS) @ P[:3, :3].T + P[:3, 3]


# ------------------------------------------------------------------------------- grasp


def numpy_of(function):
    return lambda x: np.asarray(function(jnp.asarray(x)))


def find_grasp(hand: Hand, name: str, seed: int = 0):
    obj = OBJECTS[name]
    chart, field = obj["chart"], obj["field"]
    n = len(hand.tree.joint_names)
    centre = jnp.asarray(CENTRE)

    def targets(height, gamma):
        uv = contact_uv(name, height, gamma)
        p, nrm = jax.vmap(chart)(uv[:, 0], uv[:, 1])
        return centre + p + TIP_RADIUS * nrm

    def unpack(x):
        return x[:n], x[n], x[n + 1], x[n + 2]  # q, height, gamma, t

    def equalities(x):
        q, h, g, _ = unpack(x)
        return (hand.tip_centres(q) - targets(h, g)).reshape(-1)

    def inequalities(x):
        q, _, _, t = unpack(x)
        caps, palm = hand.body_points(q)
        clear_caps = field(caps - centre) - hand.capsule_radii[:, None] - CLEARANCE
        clear_palm = field(palm - centre) - CLEARANCE
        P = hand.poses(q)
        normal = P[hand.palm, :3, 2]  # the palm normal, flange z
        down = -normal[2] - math.cos(math.radians(18.0))
        above = P[hand.palm, 2, 3] - centre[2] - 0.05
        return jnp.concatenate(
            [clear_caps.reshape(-1), clear_palm, jnp.stack([down, above]), hand.margins(q) - t]
        )

    middle = (hand.lower + hand.upper) / 2
    half_range = (hand.upper - hand.lower) / 2

    def objective(x):
        """The smallest margin t, less a small pull of every joint towards the middle of
        its range (which settles the joints the margin leaves free)."""
        q, _, _, t = unpack(x)
        return -t + CENTRING * jnp.sum(((q - middle) / half_range) ** 2)

    objective_grad = jax.jit(jax.grad(objective))
    objective = jax.jit(objective)
    eq, eq_jac = jax.jit(equalities), jax.jit(jax.jacfwd(equalities))
    ineq, ineq_jac = jax.jit(inequalities), jax.jit(jax.jacfwd(inequalities))
    lo_h, hi_h = obj["height"]
    rng = np.random.default_rng(seed)
    best = None
    for attempt in range(6):
        q = np.concatenate([ARM_GUESS, np.tile(FINGER_GUESS, 3)])
        if attempt:
            q = q + rng.normal(scale=0.15, size=n)
        x0 = np.concatenate([q, [(lo_h + hi_h) / 2, 0.0, 0.0]])
        bounds = [
            (float(lo) + MARGIN, float(hi) - MARGIN)
            for lo, hi in zip(hand.tree.lower, hand.tree.upper, strict=True)
        ]
        # panda_joint7 (the flange's turn) keeps room for TURN about the vertical either
        # way, and 0.25 rad more for the rest of the arm's drift along the way
        bounds[6] = (bounds[6][0] + TURN + 0.25, bounds[6][1] - TURN - 0.25)
        bounds += [(lo_h, hi_h), (-math.pi, math.pi), (0.0, 2.0)]
        x0 = np.clip(x0, [b[0] for b in bounds], [b[1] for b in bounds])
        result = minimize(
            numpy_of(objective),
            x0,
            jac=numpy_of(objective_grad),
            bounds=bounds,
            constraints=[
                {"type": "eq", "fun": numpy_of(eq), "jac": numpy_of(eq_jac)},
                {"type": "ineq", "fun": numpy_of(ineq), "jac": numpy_of(ineq_jac)},
            ],
            method="SLSQP",
            options={"maxiter": 500, "ftol": 1e-12},
        )  # fmt: skip
        x = result.x
        ok = np.abs(eq(x)).max() < 1e-7 and np.asarray(ineq(x)).min() > -1e-7
        if ok and (best is None or x[-1] > best[-1]):
            best = x
    if best is None:
        raise RuntimeError(f"{name}: no grasp found")
    q, h, g, _ = unpack(best)
    # Polish onto the targets exactly (SLSQP stops at ~1e-8).
    q = np.asarray(hand.solve(jnp.asarray(q), targets(h, g)).q)
    uv = np.array(contact_uv(name, h, g))
    turn = 0 if name == "cylinder" else 1  # the periodic chart coordinate, to (-pi, pi]
    uv[:, turn] = np.angle(np.exp(1j * uv[:, turn]))
    return q, float(h), float(g), uv


# --------------------------------------------------------------------------- following


def follow(hand: Hand, name: str, q0, uv, axis, seed: str):
    """The fingertips following contacts fixed on the object while it is carried by CARRY
    and turned by TURN about ``axis`` (through its centre), STEPS steps of solve_tips over
    all 19 joints. ``seed``: "chain" starts each step from the last step's joints;
    "rigid" first moves the arm alone so that the palm follows the object rigidly
    (:meth:`Hand.solve_palm`, from the last step's joints), then starts there."""
    obj = OBJECTS[name]
    p, nrm = jax.vmap(obj["chart"])(jnp.asarray(uv[:, 0]), jnp.asarray(uv[:, 1]))
    local = np.asarray(p + TIP_RADIUS * nrm)  # object frame
    q = jnp.asarray(q0)
    palm_local = np.asarray(hand.palm_points_world(q)) - CENTRE  # object frame at start
    worst_miss, worst_margin, worst_clear = 0.0, float(hand.margins(q).min()), math.inf
    for k in range(1, STEPS + 1):
        s = k / STEPS
        R = rotation(axis, s * TURN)
        centre = CENTRE + s * CARRY
        targets = centre + local @ R.T
        if seed == "rigid":
            q = hand.solve_palm(q, jnp.asarray(centre + palm_local @ R.T)).q
        result = hand.solve(q, jnp.asarray(targets))
        q = result.q
        worst_miss = max(worst_miss, float(result.miss.max()))
        worst_margin = min(worst_margin, float(hand.margins(q).min()))
        worst_clear = min(worst_clear, clearance(hand, name, np.asarray(q), centre, R))
    return dict(
        max_miss_m=worst_miss,
        min_joint_margin_rad=worst_margin,
        min_clearance_m=worst_clear,
        q_end=dict(zip(hand.tree.joint_names, np.asarray(q).round(4).tolist(), strict=True)),
    )


def tip_miss(hand: Hand, name, q, uv) -> float:
    """Largest distance of a fingertip centre from ``point + TIP_RADIUS * normal`` of its
    contact at the start pose, m."""
    p, nrm = jax.vmap(OBJECTS[name]["chart"])(jnp.asarray(uv[:, 0]), jnp.asarray(uv[:, 1]))
    targets = CENTRE + np.asarray(p + TIP_RADIUS * nrm)
    return float(
        np.linalg.norm(np.asarray(hand.tip_centres(jnp.asarray(q))) - targets, axis=1).max()
    )


def clearance(hand: Hand, name, q, centre, R):
    """Smallest distance of the finger capsules and the palm's far face from the object
    (exact fields), m."""
    caps, palm = hand.body_points(jnp.asarray(q))
    exact = OBJECTS[name]["exact"]
    local_caps = (np.asarray(caps) - centre) @ R
    local_palm = (np.asarray(palm) - centre) @ R
    d_caps = exact(local_caps) - np.asarray(hand.capsule_radii)[:, None]
    return float(min(d_caps.min(), exact(local_palm).min()))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.hand_grasp_study")
    parser.add_argument("-o", "--output", default=str(OUT))
    args = parser.parse_args(argv)
    hand = Hand()
    names = hand.tree.joint_names
    results = {"urdf": "examples/robots/panda-hand.urdf", "base": BASE.tolist(), "objects": {}}
    for name in OBJECTS:
        q, h, g, uv = find_grasp(hand, name)
        P = np.asarray(hand.poses(jnp.asarray(q)))
        palm = P[hand.palm]
        entry = {
            "object": OBJECTS[name]["shape"],
            "start": [*CENTRE.tolist(), 1.0, 0.0, 0.0, 0.0],
            "contacts": {t: uv[k].tolist() for k, t in enumerate(TIPS)},
            "q": dict(zip(names, q.tolist(), strict=True)),
            "min_joint_margin_rad": float(hand.margins(jnp.asarray(q)).min()),
            "tightest_joint": names[int(np.argmin(hand.margins(jnp.asarray(q))))],
            "tip_miss_m": tip_miss(hand, name, q, uv),
            "clearance_m": clearance(hand, name, q, CENTRE, np.eye(3)),
            "palm_origin": palm[:3, 3].round(4).tolist(),
            "palm_normal": palm[:3, 2].round(4).tolist(),
            "follow": {},
        }
        for label, axis in (("turn about world x", (1, 0, 0)), ("turn about world z", (0, 0, 1))):
            for seed in ("chain", "rigid"):
                f = follow(hand, name, q, uv, axis, seed)
                f["goal"] = [*(CENTRE + CARRY).tolist(), *quaternion(rotation(axis, TURN))]
                entry["follow"][f"{label}, seed {seed}"] = f
        results["objects"][name] = entry
        print(name, json.dumps({k: v for k, v in entry.items() if k != "q"}, indent=1))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    (out / "report.md").write_text(report(results))
    return 0


def report(results) -> str:
    lines = [
        "# Tripod grasps of panda-hand.urdf",
        "",
        f"Panda base `{results['base']}`; object centre {CENTRE.tolist()}, identity "
        "orientation at the start; fingertip radius 0.012 m.",
        "",
    ]
    for name, e in results["objects"].items():
        lines += [f"## {name} {e['object']}", "", "contacts (chart 0, `[u, v]`):", ""]
        lines += [f"- {t}: [{uv[0]:.6f}, {uv[1]:.6f}]" for t, uv in e["contacts"].items()]
        q = ", ".join(f"{k} = {v:.6f}" for k, v in e["q"].items())
        lines += ["", "q (rad):", "", f"    {q}"]
        lines += [
            "",
            f"smallest joint margin {e['min_joint_margin_rad']:.3f} rad ({e['tightest_joint']}); "
            f"finger/palm clearance {e['clearance_m'] * 1e3:.1f} mm; palm at "
            f"{e['palm_origin']}, normal {e['palm_normal']}",
            "",
            "| motion | largest miss (m) | smallest joint margin (rad) | smallest clearance (mm) |",
            "|---|---|---|---|",
        ]
        for label, f in e["follow"].items():
            lines.append(
                f"| {label} | {f['max_miss_m']:.2e} | {f['min_joint_margin_rad']:.3f} | "
                f"{f['min_clearance_m'] * 1e3:.1f} |"
            )
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
