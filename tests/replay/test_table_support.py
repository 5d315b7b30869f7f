"""A planar object on its table: slid at a constant twist, it stays on the table (its
foot touches at every timestep) and the table's mean wrench is the planner's ellipsoidal
limit surface (MODEL.md §5, written out here in NumPy) at the measured twist.

With the foot's contact as stiff as the fingertips' (``solref`` 2 timesteps), the foot
chatters while sliding: the object leaves the table every few steps (it hops at about
5 mm/s), the table's friction comes and goes, and the fingertips' friction that holds it
in the plane uses their cones up (the plans' fixed contacts then slip)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from reconfig.config.loading import load_scene
from reconfig.planar import model as planar_model
from reconfig.replay.mjcf_model import replay_model
from reconfig.replay.replay_settings import ReplaySettings
from tests.paths import EXAMPLES

GRAVITY = 9.80665
TWIST = np.array([0.01, -0.0096, 0.3927])  # m/s, m/s, rad/s: a step of a real plan


def _slide(settings: ReplaySettings):
    """Slide the ellipse at TWIST (the limit surface's wrench fed forward and a velocity
    servo on its x, y, theta joints, the fingertips far above it); per timestep of the
    last 0.2 s: whether the foot touches, the object's vertical velocity, its twist and
    the table's wrench on it."""
    scene = load_scene(EXAMPLES / "three-arms-ellipse.toml")
    n = len(scene.agents)
    tips = np.array([[0.3 * i, 0.0, 1.0] for i in range(n)])
    rm = replay_model(
        scene, settings, np.asarray(scene.object.start), tips, np.stack([np.eye(3)] * n)
    )
    model, data = rm.model, mujoco.MjData(rm.model)

    def dof(name):
        return int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)])

    planar, z = [dof("x"), dof("y"), dof("theta")], dof("z")
    foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "foot")
    gains = np.array([50.0, 50.0, 0.5])
    c = float(planar_model.mass_properties(scene.object).mean_distance)
    push = -_limit_surface(TWIST, scene.object.mass, scene.environment.support_friction, c)
    ticks = int(round(0.2 / settings.timestep))
    touching, vertical, twists, wrenches = [], [], [], []
    for j in range(3 * ticks):
        moving = j >= ticks  # at rest first, then sliding
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[planar] = gains * (moving * TWIST - data.qvel[planar]) + moving * push
        mujoco.mj_step(model, data)
        if j >= 2 * ticks:
            geoms = {(int(c.geom1), int(c.geom2)) for c in data.contact[: data.ncon]}
            touching.append(any(foot in g for g in geoms))
            vertical.append(data.qvel[z])
            twists.append(data.qvel[planar].copy())
            wrenches.append(data.qfrc_constraint[planar].copy())
    return scene, np.array(touching), np.array(vertical), np.array(twists), np.array(wrenches)


def _limit_surface(twist, mass, mu, c):
    f_max, m_max = mu * mass * GRAVITY, mu * mass * GRAVITY * c
    scale = np.sqrt(f_max**2 * (twist[0] ** 2 + twist[1] ** 2) + m_max**2 * twist[2] ** 2)
    return -np.array([f_max**2 * twist[0], f_max**2 * twist[1], m_max**2 * twist[2]]) / scale


@pytest.fixture(scope="module")
def slid():
    return _slide(ReplaySettings())


def test_a_sliding_object_stays_on_its_table(slid):
    _, touching, vertical, _, _ = slid
    assert touching.all()
    assert np.abs(vertical).max() < 1e-4  # m/s (hopping: about 5e-3)


def test_the_tables_wrench_is_the_planners_limit_surface(slid):
    scene, _, _, twists, wrenches = slid
    twist = twists.mean(axis=0)
    np.testing.assert_allclose(twist, TWIST, rtol=0.02)
    c = float(planar_model.mass_properties(scene.object).mean_distance)
    expected = _limit_surface(twist, scene.object.mass, scene.environment.support_friction, c)
    np.testing.assert_allclose(wrenches.mean(axis=0), expected, rtol=0.01)
