#!/usr/bin/python3
"""Turns bench/dense_density output into a VDB FloatGrid "density" (Debian's python3-openvdb,
which only Debian's own /usr/bin/python3 can import).

usage: vdb_from_dense.py IN.raw NX NY NZ OX OY OZ VOXEL_SIZE OUT.vdb
"""
import sys

import numpy as np
import pyopenvdb as vdb

raw, nx, ny, nz, ox, oy, oz, h, out = sys.argv[1:]
nx, ny, nz = int(nx), int(ny), int(nz)
ox, oy, oz, h = float(ox), float(oy), float(oz), float(h)
# x fastest in the file: index [z][y][x]; OpenVDB's copyFromArray takes [x][y][z].
dense = np.fromfile(raw, dtype=np.float32).reshape(nz, ny, nx).transpose(2, 1, 0).copy()
grid = vdb.FloatGrid()
grid.copyFromArray(dense, tolerance=0.0)
grid.name = "density"
grid.gridClass = vdb.GridClass.FOG_VOLUME
# Voxel (i, j, k) has its centre at origin + (i, j, k)·h.
grid.transform = vdb.createLinearTransform(voxelSize=h)
grid.transform.translate((ox, oy, oz))
vdb.write(out, grids=[grid])
print(f"{out}: {grid.activeVoxelCount()} active voxels")
