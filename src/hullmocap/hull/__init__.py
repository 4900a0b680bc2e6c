"""The voxel visual hull (paper section 6; docs/hull.md).

- ``grid``: :class:`VoxelGrid`, the capture volume's cubic voxels
- ``carve``: lookup tables from voxels to pixels, :class:`HullCarver`, partial hulls
- ``rle``: run-length encoding of masks and hulls (the ``HMRL`` format, docs/formats.md)
"""

from . import rle
from .carve import HullCarver, intersect_partial_hulls
from .grid import VoxelGrid

__all__ = ["VoxelGrid", "HullCarver", "intersect_partial_hulls", "rle"]
