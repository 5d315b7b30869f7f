"""The planar world (dimension = 2): discs, ellipses and rounded polygons moved by 3R arms."""
