"""hullmocap: marker-free multi-camera human motion capture on a CPU.

A reimplementation of Theobalt, Magnor, Schüler and Seidel, "Multi-Layer Skeleton Fitting for
Online Human Motion Capture" (2002). Conventions: ``docs/conventions.md``; file formats:
``docs/formats.md``.

The package exposes only its version; each stage is a subpackage that names its modules and
public API in its ``__init__`` (README, "Layout"): ``validate`` and ``fileio`` (argument
validation, atomic writes and TOML), ``camera``, ``silhouette``, ``hull``, ``skeleton``,
``tracking``, ``fit``, ``capture``, ``synth``, ``calibrate``, ``export``, ``pipeline``,
``evaluation``, ``viz`` and ``cli``.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
