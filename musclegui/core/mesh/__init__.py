"""Surfaces and grids: repair, arrays, queries and locators, voxels, isosurfaces, fitting, polylines."""
