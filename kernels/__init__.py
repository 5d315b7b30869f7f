"""Pure ``jax.numpy`` kernels: shapes, arms, contact mechanics, collision distances.

Every function here is written for one contact, one agent or one shape, works under
``jax.vmap`` and ``jax.jit`` (fixed-length loops, no Python control flow on traced
values), keeps the dtype of its inputs, and never calls ``jax.jit`` itself. Nothing here
imports ``reconfig``.
"""
