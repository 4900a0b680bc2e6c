"""Exports of a fitted motion: ``motion.bvh`` (:mod:`.bvh`), ``joints.trc`` (:mod:`.trc`) and
``joints.npz`` (:mod:`.npz`), one module per format (docs/formats.md, docs/export.md)."""

from .bvh import write_bvh
from .npz import read_joints, write_joints
from .trc import write_trc

__all__ = ["write_bvh", "write_trc", "write_joints", "read_joints"]
