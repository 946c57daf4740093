"""Shared look of every sledmj figure and render: limb and gait colours, sizes, saving.

Limb colours (Okabe-Ito, colour-blind safe): left limbs blue, right limbs orange, hind darker
than fore. Every sledmj figure and MuJoCo render uses :data:`LIMB_COLORS` for ``LH, LF, RF, RH``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from sledmj.model.legs import LIMBS

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

LIMB_COLORS: dict[str, str] = {
    "LH": "#0072B2",  # blue
    "LF": "#56B4E9",  # sky blue
    "RF": "#E69F00",  # orange
    "RH": "#D55E00",  # vermillion
}
"""Colour of each limb, as hex strings; also usable as RGB via :func:`limb_rgb`."""

GAIT_COLORS: dict[str, str] = {
    "TranL": "#1B9E77",  # teal
    "TranR": "#7570B3",  # violet
    "RotL": "#E7298A",   # magenta
    "RotR": "#66A61E",   # green
    "other": "#999999",  # grey
}
"""Colour of each gait label."""

LIMB_ORDER: tuple[str, ...] = LIMBS
"""Anatomical limb order (:data:`sledmj.model.legs.LIMBS`)."""
DPI = 150
FORMATS: tuple[str, ...] = ("png", "pdf")


def limb_rgb(limb: str) -> tuple[float, float, float]:
    """A limb's colour as an RGB triple in [0, 1] (e.g. for MuJoCo ``rgba``)."""
    h = LIMB_COLORS[limb].lstrip("#")
    return tuple(int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))  # type: ignore[return-value]


def new_figure(width: float, height: float, nrows: int = 1, ncols: int = 1, **kwargs) -> tuple[Figure, object]:
    """A figure on matplotlib's Agg canvas (no GUI backend, no pyplot state) and its axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(nrows, ncols, **kwargs)
    return fig, axes


def figure_axes(fig: Figure | None, width: float, height: float, nrows: int = 1, ncols: int = 1,
                **kwargs) -> tuple[Figure, object]:
    """``fig`` (a new :func:`new_figure` of ``width x height`` when None) and its new subplots."""
    if fig is None:
        return new_figure(width, height, nrows, ncols, **kwargs)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def new_axes(width: float = 6.0, height: float = 4.0) -> Axes:
    fig, ax = new_figure(width, height)
    return ax  # type: ignore[return-value]


#: The narrowest raster figure :func:`save` writes, pixels (a report's figures stay readable).
MIN_WIDTH_PX = 1200


def raster_dpi(fig: Figure, dpi: float, min_width_px: int = MIN_WIDTH_PX) -> float:
    """``dpi``, raised where needed so that ``fig`` is at least ``min_width_px`` pixels wide."""
    import math

    return max(float(dpi), math.ceil(min_width_px / fig.get_figwidth()))


def save(fig: Figure, out_dir: str | Path, stem: str, formats: Iterable[str] = FORMATS, dpi: int = DPI,
         min_width_px: int = MIN_WIDTH_PX) -> list[Path]:
    """Save ``fig`` as ``out_dir/stem.<fmt>`` for each format; return the paths.

    Raster files are at least ``min_width_px`` wide: ``dpi`` is raised for a figure too small
    for it (:func:`raster_dpi`); vector formats are unaffected.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{stem}.{fmt}"
        d = raster_dpi(fig, dpi, min_width_px) if fmt in ("png", "jpg", "jpeg", "tif", "tiff", "webp") else dpi
        fig.savefig(path, dpi=d, metadata={"Creator": "sledmj"} if fmt == "png" else None)
        paths.append(path)
    return paths
