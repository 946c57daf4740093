"""Data-side figures: files written, what is drawn, the shared palette, the README images."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import synthetic

from sledmj.data import load_recording
from sledmj.figures import LIMB_COLORS
from sledmj.reports.recording import write_recording_figures
from sledmj.figures.footfall import footfall_force_figure, pick_stretch, plot_footfall, plot_template_footfall
from sledmj.figures.frequency import plot_stride_frequency
from sledmj.figures.network import MAX_RADIUS, POSITIONS, plot_network
from sledmj.figures.style import limb_rgb, new_axes
from sledmj.data.stats import compute_stats
from sledmj.cli.stats import main as stats_main
from sledmj.data.strides import segment
from sledmj.data.templates import build_templates

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def analysed(tmp_path: Path):
    syn, path = synthetic.write_standard(tmp_path)
    rec = load_recording(path)
    seg = segment(rec)
    return syn, rec, seg, compute_stats(rec, seg)


def test_palette() -> None:
    assert list(LIMB_COLORS) == ["LH", "LF", "RF", "RH"] and len(set(LIMB_COLORS.values())) == 4
    assert limb_rgb("LH") == pytest.approx((0.0, 114 / 255, 178 / 255))


def test_write_recording_figures(analysed, tmp_path: Path) -> None:
    _, rec, seg, stats = analysed
    paths = write_recording_figures(rec, seg, stats, out_dir=tmp_path / "figs")
    names = sorted(p.name for p in paths)
    key = rec.metadata.key
    assert names == sorted(f"{kind}_{key}.{fmt}" for kind in ("footfall", "templates", "network", "frequency") for fmt in ("png", "pdf"))
    for p in paths:
        head = p.read_bytes()[:8]
        assert head.startswith(b"\x89PNG") if p.suffix == ".png" else head.startswith(b"%PDF")


def test_helpers_draw_into_the_given_axes(analysed) -> None:
    _, rec, seg, stats = analysed
    for draw in (lambda ax: plot_footfall(rec, seg, ax=ax), lambda ax: plot_network(stats, ax=ax),
                 lambda ax: plot_stride_frequency(stats, seg, ax=ax),
                 lambda ax: plot_template_footfall(build_templates(rec).gaits["RotL"], ax=ax)):
        ax = new_axes()
        assert draw(ax) is ax


def test_footfall_bars_are_the_stance_bouts(analysed) -> None:
    syn, rec, seg, _ = analysed
    ax = plot_footfall(rec, seg, first_stride=2, n_strides=3)
    bars = ax.collections  # one BrokenBarHCollection per limb, top row LH
    assert len(bars) == 4
    assert [len(b.get_paths()) for b in bars] == [3, 3, 3, 3]  # one stance per limb per stride
    assert [t.get_text() for t in ax.texts] == synthetic.SEQUENCE[2:5]
    assert pick_stretch(seg, 4) == 4  # the first window with 4 distinct gaits: TranR, RotL, TranL, RotR
    fig = footfall_force_figure(rec, seg, n_strides=4)
    assert len(fig.axes) == 2 and fig.get_suptitle().endswith("strides 4-7")


def test_network_areas_follow_usage(analysed) -> None:
    _, _, _, stats = analysed
    ax = plot_network(stats)
    radii = sorted(round(p.radius, 9) for p in ax.patches if type(p).__name__ == "Circle")
    shares = sorted(n / stats.strides for g, n in stats.gaits.items() if g != "other")
    assert radii == pytest.approx([MAX_RADIUS * math.sqrt(s) for s in shares])
    labels = [t.get_text() for t in ax.texts]
    assert "RotL\n44.4 % (4)" in labels and "50.0 %" in labels and "25.0 %" in labels


def test_network_layout_transverse_above_rotary_left_beside_right(analysed) -> None:
    from matplotlib.patches import Circle

    _, _, _, stats = analysed
    ax = plot_network(stats)
    centre = {p.get_gid(): p.center for p in ax.patches if isinstance(p, Circle)}
    assert set(centre) == {"TranL", "TranR", "RotL", "RotR"}
    assert centre == {g: pytest.approx(xy) for g, xy in POSITIONS.items()}  # the drawn nodes are the module's layout
    assert min(centre["TranL"][1], centre["TranR"][1]) > max(centre["RotL"][1], centre["RotR"][1])
    assert max(centre["TranL"][0], centre["RotL"][0]) < min(centre["TranR"][0], centre["RotR"][0])


def test_readme_images_exist_and_are_small() -> None:
    img = ROOT / "docs" / "img"
    for name in ("network_individual_1.png", "network_individual_2.png", "footfall_individual_1.png"):
        path = img / name
        assert path.is_file() and 10_000 < path.stat().st_size < 300_000, name


def test_stats_cli_plots_both_recordings(data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert stats_main(["--all", "--data", str(data_dir), "--plot", str(tmp_path)]) == 0
    written = sorted(p.name for p in tmp_path.iterdir())
    assert len(written) == 16 and "network_individual_2.png" in written
    assert "Individual 1" in capsys.readouterr().out
    arr = np.asarray(__import__("matplotlib.image", fromlist=["imread"]).imread(tmp_path / "network_individual_1.png"))
    assert arr.ndim == 3 and arr.shape[0] > 400


def test_saved_raster_figures_are_at_least_1200_px_wide(tmp_path):
    from PIL import Image

    from sledmj.figures.style import MIN_WIDTH_PX, new_figure, save

    fig, ax = new_figure(6.4, 3.0)
    ax.plot([0, 1], [0, 1])
    png, = save(fig, tmp_path, "small", formats=("png",), dpi=80)  # 512 px at the asked dpi
    assert Image.open(png).size[0] >= MIN_WIDTH_PX
    wide, = save(new_figure(12.0, 3.0)[0], tmp_path, "wide", formats=("png",), dpi=150)
    assert Image.open(wide).size[0] == 1800  # a figure already wide enough keeps its dpi
