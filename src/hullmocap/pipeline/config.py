"""The typed configuration of ``hullmocap run`` (``--config FILE.toml``, written back as
``OUT/config.toml`` so that any run can be repeated exactly).

One table per stage, each the stage's own dataclass (defaults in one place, validated on
creation); ``[run]`` holds the runner's own settings::

    [run]
    frames = [0, 300]        # capture frames [start, stop); absent: all
    init_frame = 12          # absent: the first frame in the initialization pose
    voxels = 64              # absent: capture.toml's
    volumes = true           # save silhouettes and hulls per frame (RLE)
    report = true            # report.html and pictures; report_video = overlay.mp4
    body_frames = 5
    background_frames = 30
    [silhouette]             # hullmocap.silhouette.model.SilhouetteConfig
    [tracking]               # hullmocap.tracking.config.TrackingConfig
    [fit]                    # hullmocap.fit.fitter.FitConfig

Unknown tables and keys are errors that name them (a typo must not silently run the defaults).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field, fields, replace
from typing import Any

from hullmocap.fileio import read_toml, write_toml
from hullmocap.fit.fitter import FitConfig
from hullmocap.silhouette.model import BACKGROUND_FRAMES, SilhouetteConfig
from hullmocap.tracking.start import INIT_SEARCH
from hullmocap.tracking.tracker import TrackingConfig

from .frame import BODY_FRAMES, HULL_GROUPS

CONFIG_FORMAT_VERSION = 1
STAGE_TABLES = {"silhouette": SilhouetteConfig, "tracking": TrackingConfig, "fit": FitConfig}


@dataclass(frozen=True)
class RunConfig:
    """Everything a run depends on besides the capture folder itself."""

    frames: tuple[int, int] | None = None   # capture frames [start, stop); None: all
    init_frame: int | None = None           # None: found (first frame in the init pose)
    voxels: int | None = None               # None: capture.toml's
    volumes: bool = True                    # save silhouettes and hulls (volumes/)
    body_frames: int = BODY_FRAMES          # init frames held back to estimate the body
    background_frames: int = BACKGROUND_FRAMES  # background frames per camera for the model
    init_search: int = INIT_SEARCH          # frames searched for the initialization pose
    checkpoint_every: int = 100             # frames between checkpoints for --resume (0: none)
    report: bool = True                     # write report.html and its pictures (docs/report.md)
    report_video: bool = True               # ... with the overlay video (overlay.mp4)
    hull_groups: Any = HULL_GROUPS          # partial hulls per camera group: "pairs", "all", [[names]]
    silhouette: SilhouetteConfig = field(default_factory=SilhouetteConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    fit: FitConfig = field(default_factory=FitConfig)

    def __post_init__(self):
        def integer(name, v, low):
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"run {name}: expected an integer >= {low}, got {v!r}")
        if self.frames is not None:
            f = self.frames
            if (not isinstance(f, (tuple, list)) or len(f) != 2 or
                    any(isinstance(v, bool) or not isinstance(v, int) for v in f) or
                    not 0 <= f[0] < f[1]):
                raise ValueError(f"run frames: expected [start, stop) with 0 <= start < stop, got {f!r}")
            object.__setattr__(self, "frames", (int(f[0]), int(f[1])))
        if self.init_frame is not None:
            integer("init_frame", self.init_frame, 0)
        if self.voxels is not None:
            integer("voxels", self.voxels, 8)
        for key in ("volumes", "report", "report_video"):
            if not isinstance(getattr(self, key), bool):
                raise ValueError(f"run {key}: expected true or false, got {getattr(self, key)!r}")
        integer("body_frames", self.body_frames, 1)
        integer("background_frames", self.background_frames, 1)
        integer("init_search", self.init_search, 1)
        integer("checkpoint_every", self.checkpoint_every, 0)
        g = self.hull_groups
        if isinstance(g, list):
            object.__setattr__(self, "hull_groups", tuple(tuple(x) if isinstance(x, list) else x for x in g))
        if not (self.hull_groups in ("pairs", "all") or (isinstance(self.hull_groups, tuple) and all(
                isinstance(x, tuple) and x and all(isinstance(n, str) for n in x) for x in self.hull_groups))):
            raise ValueError(f"run hull_groups: expected \"pairs\", \"all\" or a list of lists of "
                             f"camera names, got {self.hull_groups!r}")

    # -- TOML -----------------------------------------------------------------------------
    def to_toml_dict(self) -> dict[str, Any]:
        """The config.toml content (None values left out, improvements written explicitly)."""
        run = {}
        for f in fields(self):
            if f.name in STAGE_TABLES:
                continue
            v = getattr(self, f.name)
            if v is not None:
                run[f.name] = [list(x) if isinstance(x, tuple) else x for x in v] if isinstance(v, tuple) else v
        out: dict[str, Any] = {"format_version": CONFIG_FORMAT_VERSION, "run": run}
        for name in STAGE_TABLES:
            stage = getattr(self, name)
            if isinstance(stage, FitConfig):
                stage = stage.resolved()
            out[name] = {k: (list(v) if isinstance(v, tuple) else v)
                         for k, v in dataclasses.asdict(stage).items() if v is not None}
        return out

    @classmethod
    def from_toml_dict(cls, data: dict[str, Any], source: str = "config.toml") -> "RunConfig":
        known = {"format_version", "run", *STAGE_TABLES}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{source}: unknown tables or keys {unknown}; expected some of {sorted(known)}")
        version = data.get("format_version", CONFIG_FORMAT_VERSION)
        if version != CONFIG_FORMAT_VERSION:
            raise ValueError(f"{source}: format_version {version!r}; this hullmocap reads "
                             f"{CONFIG_FORMAT_VERSION}")
        kwargs: dict[str, Any] = {}
        run = data.get("run", {})
        names = {f.name for f in fields(cls)} - set(STAGE_TABLES)
        bad = sorted(set(run) - names)
        if bad:
            raise ValueError(f"{source}: [run] has unknown keys {bad}; expected some of {sorted(names)}")
        kwargs.update(run)
        for name, stage_cls in STAGE_TABLES.items():
            table = data.get(name, {})
            allowed = {f.name for f in fields(stage_cls)}
            bad = sorted(set(table) - allowed)
            if bad:
                raise ValueError(f"{source}: [{name}] has unknown keys {bad}; expected some of {sorted(allowed)}")
            try:
                kwargs[name] = stage_cls(**table)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{source}: [{name}]: {exc}") from None
        try:
            return cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> "RunConfig":
        return cls.from_toml_dict(read_toml(path), source=str(path))

    def dump(self, path: str | os.PathLike) -> None:
        write_toml(path, self.to_toml_dict(),
                   header="hullmocap run configuration (docs/run.md); rerun with --config")

    def with_overrides(self, **changes) -> "RunConfig":
        """A copy with the non-None ``changes`` applied (``fit_mode`` sets ``fit.mode``)."""
        changes = {k: v for k, v in changes.items() if v is not None}
        mode = changes.pop("fit_mode", None)
        out = replace(self, **changes)
        if mode is not None:
            out = replace(out, fit=replace(out.fit, mode=mode))
        return out
