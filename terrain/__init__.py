"""Procedural terrain: sinusoid height fields (numpy), their meshes (trimesh),
seeded terrain sets on disk, and the ``terrain`` CLI commands.

Everything here produces :class:`skatesim.description.Terrain` values; the
backends compile those and never import this package.
"""
from skatesim.terrain.heightfield import (analytic_height, flat_terrain, grid_coordinates,
                                          interpolate_height, interpolation_bound, sinusoid_height,
                                          sinusoid_heightfield, terrain_mesh, terrain_of_amplitude)
from skatesim.terrain.sets import (generate_terrain_set, load_terrain, load_terrain_set, mesh_terrain_set,
                                   read_index, save_terrain)

__all__ = [
    "analytic_height", "flat_terrain", "generate_terrain_set", "grid_coordinates", "interpolate_height",
    "interpolation_bound", "load_terrain", "load_terrain_set", "mesh_terrain_set", "read_index", "save_terrain",
    "sinusoid_height", "sinusoid_heightfield", "terrain_mesh", "terrain_of_amplitude",
]
