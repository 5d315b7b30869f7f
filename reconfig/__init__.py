"""reconfig: object reconfiguration planning for dextrous robot agents."""

import jax

# Host code is float64 throughout; the annealing kernel casts to float32 itself.
jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"
