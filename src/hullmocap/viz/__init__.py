"""Pictures of a run: overlay videos, plots, 3D views and the self-contained ``report.html``
(docs/report.md). :func:`write_report` is the entry point; the modules, one concept each:

- ``results_folder``: a results folder opened for pictures (joints, features, run.json, volumes)
- ``draw``: outlines, features and the skeleton drawn on camera images
- ``overlay``: per-camera overlay panels, the grid of all cameras, overlay videos
- ``video``: H.264 MP4 writing and probing (PyAV)
- ``plots``: rho/phi over time, per-joint errors, time per stage (matplotlib, Agg)
- ``view3d``: hull voxels and skeleton in 3D (matplotlib)
- ``metrics``: per-joint errors, MPJPE, flexion against the truth
- ``page``: the HTML of the page (sections, tables, embedded figures)
- ``report``: :func:`write_report`, which writes the pictures and the page
- ``refresh``: what shows a fit kept in step with it after a refit (:func:`refit_results`,
  ``hullmocap fit``; :func:`refresh_after_refit`)
"""

from .metrics import ErrorSummary, joint_errors, summarize_errors, true_flexion
from .overlay import overlay_frames, overlay_panel, tile, write_overlay_video
from .plots import figure_png, plot_joint_errors, plot_limb_angles, plot_stage_times
from .refresh import refit_results, refresh_after_refit
from .report import Report, write_report
from .results_folder import Features, Results
from .video import VideoInfo, VideoWriter, probe_video
from .view3d import plot_view3d, surface_voxels

__all__ = ["write_report", "Report", "Results", "Features", "overlay_frames", "overlay_panel",
           "tile", "write_overlay_video", "VideoWriter", "VideoInfo", "probe_video",
           "plot_limb_angles", "plot_joint_errors", "plot_stage_times", "figure_png",
           "plot_view3d", "surface_voxels", "joint_errors", "summarize_errors", "true_flexion",
           "ErrorSummary", "refit_results", "refresh_after_refit"]
