"""Parts of the spatial annealing kernel written chain-minor (chains on the last axis),
tested equal to the readable kernels of :mod:`kernels.spatial` that define them."""
