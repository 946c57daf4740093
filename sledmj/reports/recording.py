"""The figures of a recording: what ``python -m sledmj.stats --plot DIR`` writes, and the README's.

The README figures in ``docs/img`` are regenerated with::

    python -c "from sledmj.reports.recording import write_readme_figures; write_readme_figures(data='../shared/data/sled-dogs')"
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from sledmj.figures.style import save

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording
    from sledmj.data.stats import RecordingStats
    from sledmj.data.strides import Segmentation
    from sledmj.data.templates import TemplateSet


def write_recording_figures(
    recording: Recording,
    segmentation: Segmentation,
    stats: RecordingStats,
    *,
    out_dir: str | Path,
    templates: TemplateSet | None = None,
    formats: tuple[str, ...] = ("png", "pdf"),
) -> list[Path]:
    """Write the four figures of one recording as ``<kind>_<recording key>.<fmt>``; return the paths."""
    from sledmj.figures.footfall import footfall_force_figure, template_footfall_figure
    from sledmj.figures.frequency import plot_stride_frequency
    from sledmj.figures.network import plot_network
    from sledmj.data.templates import build_templates

    key = recording.metadata.key
    if templates is None:
        templates = build_templates(recording, segmentation)
    paths = save(footfall_force_figure(recording, segmentation), out_dir, f"footfall_{key}", formats)
    if templates.gaits:
        paths += save(template_footfall_figure(templates), out_dir, f"templates_{key}", formats)
    paths += save(plot_network(stats).figure, out_dir, f"network_{key}", formats)
    paths += save(plot_stride_frequency(stats, segmentation).figure, out_dir, f"frequency_{key}", formats)
    return paths


def write_readme_figures(*, data: str | Path | None = None, out_dir: str | Path = "docs/img", dpi: int = 110) -> list[Path]:
    """The README's PNGs: each individual's transition network and one footfall + force stretch."""
    from sledmj.data.locate import published_paths
    from sledmj.data.recording import load_recording
    from sledmj.figures.footfall import footfall_force_figure
    from sledmj.figures.network import plot_network
    from sledmj.data.stats import compute_stats
    from sledmj.data.strides import segment

    paths: list[Path] = []
    for k, path in enumerate(published_paths(data)):
        rec = load_recording(path)
        seg = segment(rec)
        key = rec.metadata.key
        paths += save(plot_network(compute_stats(rec, seg)).figure, out_dir, f"network_{key}", ("png",), dpi=dpi)
        if k == 0:
            paths += save(footfall_force_figure(rec, seg), out_dir, f"footfall_{key}", ("png",), dpi=dpi)
    return paths
