"""``reconfig simulate``: replay a plan in MuJoCo, an independent physics engine.

The scene becomes an MJCF model (:mod:`reconfig.replay.mjcf_model`, the world parts from
:mod:`reconfig.replay.planar_parts` and :mod:`reconfig.replay.spatial_parts`); fingertip
spheres are driven along the plan by a hybrid force/position controller
(:mod:`reconfig.replay.fingertip_control`) while the object is free
(:mod:`reconfig.replay.replay`); the errors against the plan are judged and written by
:mod:`reconfig.replay.replay_report`, :mod:`reconfig.replay.replay_figure` and
:mod:`reconfig.replay.simulate_command`. Arm links are not simulated: only the
fingertips, which the arms are assumed to drive (MODEL.md §10).
"""
