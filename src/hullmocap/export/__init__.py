"""Exports of a fitted motion, one module per format (docs/formats.md, docs/export.md).

- ``bvh``: ``motion.bvh``, the animation skeleton's rotations (:func:`write_bvh`)
- ``trc``: ``joints.trc``, the joint centres as an OpenSim marker file (:func:`write_trc`)
- ``npz``: ``joints.npz``, every per-frame result (:func:`write_joints`, :func:`read_joints`)
- ``ply``: an occupancy grid as a PLY point cloud or cube mesh (:func:`write_ply`)
- ``writer``: the fitted motion's files of a results folder at once (:func:`write_results`)
"""

from .bvh import write_bvh
from .npz import read_joints, write_joints
from .ply import write_ply
from .trc import write_trc
from .writer import write_results

__all__ = ["write_bvh", "write_trc", "write_joints", "read_joints", "write_ply", "write_results"]
