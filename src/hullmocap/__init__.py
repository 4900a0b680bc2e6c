"""hullmocap: marker-free multi-camera human motion capture on a CPU.

A reimplementation of Theobalt, Magnor, Schüler and Seidel, "Multi-Layer Skeleton Fitting for
Online Human Motion Capture" (2002). Conventions: ``docs/conventions.md``; file formats:
``docs/formats.md``.
"""

__version__ = "0.1.0"
