"""Synthetic captures with ground truth: a body of capsules and ellipsoids on a skeleton with the
15 standard joints, procedural and BVH motions, a ring of cameras, a textured room with a soft
floor shadow, an exact ray-cast renderer, and the writer of a complete capture folder.

Entry point: :func:`hullmocap.synth.generate.generate_capture`. The modules:

- ``config``: :class:`SynthConfig`, every parameter of the generator (``truth/synth.toml``)
- ``generate``: :func:`generate_capture`, a complete capture folder with its truth
- ``bones``: the synthetic skeleton, a motion as bone directions turned into joint positions
- ``bodyshape``: the person's volume, capsules and ellipsoids on the joints
- ``shapes``: analytic ray casting of capsules and ellipsoids
- ``motions``: the built-in procedural motions
- ``bvh_reader``: BVH files read, with forward kinematics
- ``retarget``: BVH motions retargeted onto the synthetic body
- ``cameras``: the ring of cameras around the capture volume
- ``scene``: the room (textured floor and walls, the light, the floor shadow)
- ``render``: the exact ray-cast renderer (shading, illumination drift, sensor noise)
- ``truth``: :class:`SynthTruth`, a synthetic capture's truth read back (the true body volume)
- ``inmemory``: :class:`RenderedCapture`, a capture rendered into memory (tests, benchmarks)
- ``fitdata``: :func:`fit_inputs`, the fit's true inputs without rendering images
- ``unsync``: :func:`unsynced_copy`, unsynchronized copies of a capture (``hullmocap sync``)
- ``board``: :func:`generate_board_capture`, calibration captures of a moving checkerboard
- ``randomize``: :func:`random_config`, captures whose body, clothes, cameras and light are
  drawn from a seed
"""

from __future__ import annotations

import importlib

#: the public API, each name from its module; imported on first use (PEP 562), so that reading
#: a synthetic truth (``hullmocap eval``: :mod:`hullmocap.synth.truth`) does not import the
#: renderer and the BVH retargeting (scipy.signal) too
_EXPORTS = {"SynthConfig": "config", "generate_capture": "generate",
            "BoardSynthConfig": "board", "generate_board_capture": "board",
            "RenderedCapture": "inmemory", "SynthTruth": "truth", "fit_inputs": "fitdata",
            "unsynced_copy": "unsync", "random_config": "randomize"}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
