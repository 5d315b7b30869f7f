"""The spatial world (dimension = 3): spheres, ellipsoids and cylinders moved by DH arms."""
