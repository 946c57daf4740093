"""Offscreen renders: real content at small size (torso where the torso is, limb colours, motion)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from sledmj.cli import render as cli_render
from sledmj.cli.common import UsageError
from sledmj.errors import SledmjError
from sledmj.render import backend, output
from sledmj.render import painter as paint
from sledmj.validation import pinned_gallop

W, H = 160, 96


@pytest.fixture(scope="module")
def painter_and_traj():
    try:
        backend.select_gl_backend()
    except backend.RenderError as exc:
        pytest.skip(str(exc))
    case = pinned_gallop("individual_2_RotL")
    from sledmj.io.solution import Solution

    traj = output.simulate_for_render(Solution(case.model, case.state0, 1, name=case.name))
    painter = paint.Painter(case.model, W, H)
    yield painter, traj
    painter.close()


def _project(painter, point: np.ndarray) -> tuple[float, float]:
    """Pixel (column, row) of a world point seen by the ``side`` camera."""
    m, d = painter.m, painter.d
    cam = m.camera("side").id
    rel = d.cam_xmat[cam].reshape(3, 3).T @ (point - d.cam_xpos[cam])
    f = 0.5 * H / math.tan(math.radians(m.cam_fovy[cam]) / 2)
    return W / 2 + f * rel[0] / -rel[2], H / 2 - f * rel[1] / -rel[2]


def test_torso_colour_where_the_torso_is(painter_and_traj):
    import mujoco

    painter, traj = painter_and_traj
    state, force = traj.states[0], traj.leg_force[0]
    rgb = painter.frame(state, force)
    seg = painter.frame(state, force, segmentation=True)
    torso_geom = painter.m.geom("torso").id
    u, v = _project(painter, painter.d.xpos[painter.m.body("torso").id].copy())
    r, c = int(round(v)), int(round(u))
    window = seg[r - 1: r + 2, c - 1: c + 2]
    assert np.any((window[..., 0] == torso_geom) & (window[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)))
    torso_px = (seg[..., 0] == torso_geom) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
    assert torso_px.sum() > 30  # a visible body, not a speck
    mean = rgb[torso_px].mean(axis=0) / 255.0
    assert np.ptp(mean) < 0.12 and mean.max() < 0.65  # the torso's neutral dark grey
    # and it is not the background: the sky above is bright
    assert rgb[2, W // 2].mean() > 200


def test_feet_carry_the_limb_colours(painter_and_traj):
    painter, traj = painter_and_traj
    seg = painter.frame(traj.states[0], traj.leg_force[0], segmentation=True)
    rgb = painter.frame(traj.states[0], traj.leg_force[0])
    colours = paint.limb_rgba()
    seen = 0
    for leg, rgba in colours.items():
        px = seg[..., 0] == painter.m.geom(f"{leg}_paw").id
        if px.sum() < 3:
            continue  # hidden behind another leg
        seen += 1
        got = rgb[px].mean(axis=0) / 255.0
        want = np.array(rgba[:3])
        assert np.argmax(got) == np.argmax(want), leg  # same dominant channel under the lighting
    assert seen >= 3


def test_frames_differ_over_the_stride(painter_and_traj):
    painter, traj = painter_and_traj
    times = output.strip_times(traj, 4)
    frames = paint.frames_at(painter, traj, times)
    assert all(f.shape == (H, W, 3) for f in frames)
    changed = np.abs(frames[0].astype(int) - frames[2].astype(int)).max(axis=2) > 30
    assert changed.mean() > 0.01


def test_strip_file(painter_and_traj, tmp_path):
    painter, traj = painter_and_traj
    frames = paint.frames_at(painter, traj, output.strip_times(traj, 3))
    path = output.write_strip(frames, tmp_path / "strip.png", ["a", "b", "c"])
    import imageio.v2 as imageio

    img = imageio.imread(path)
    assert img.shape[1] == 3 * W and img.shape[0] >= H
    assert img[..., :3].std() > 10


def test_command_line(tmp_path):
    try:
        backend.select_gl_backend()
    except backend.RenderError as exc:
        pytest.skip(str(exc))
    from sledmj.io.solution import Solution

    case = pinned_gallop("individual_1_RotR")
    sol = tmp_path / "gallop.json"
    Solution(case.model, case.state0, 1, name=case.name).save(sol)
    out = tmp_path / "strip.png"
    res = subprocess.run([sys.executable, "-m", "sledmj.render", "--solution", str(sol), "--frames", "2",
                          "--out", str(out), "--width", "96", "--height", "64"],
                         capture_output=True, text=True, env=dict(os.environ), timeout=120)
    assert res.returncode == 0, res.stderr
    assert out.is_file() and out.stat().st_size > 1000


def test_parser_needs_exactly_one_source():
    p = cli_render.build_parser()
    with pytest.raises(UsageError):  # one "error: ..." line through the shared wrapper
        p.parse_args(["--out", "x.png"])
    with pytest.raises(UsageError):
        p.parse_args(["--solution", "a.json", "--anchor-solution", "b.mat", "--out", "x.png"])
    a = p.parse_args(["--solution", "a.json", "--out", "x.png"])
    assert a.frames == 6 and not a.video and a.width == 640


@pytest.fixture
def fake_gl(monkeypatch):
    """select_gl_backend with fake probes: ``works`` lists the back-ends that open a context."""
    monkeypatch.setattr(backend, "_CHOSEN", {})
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    installed = []
    monkeypatch.setattr(backend, "_install", installed.append)
    tried: list[str] = []
    works: set[str] = set()

    def probe(backend):
        tried.append(backend)
        return None if backend in works else f"no {backend} here"

    monkeypatch.setattr(backend, "_probe", probe)
    return tried, works


def test_clear_error_without_offscreen_gl(monkeypatch, fake_gl):
    tried, _ = fake_gl
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    with pytest.raises(backend.RenderError, match="apt-get install") as err:
        backend.select_gl_backend()
    assert tried == ["egl", "osmesa"]
    assert "\n" not in str(err.value) and "MUJOCO_GL=egl: no egl here" in str(err.value)


def test_a_set_mujoco_gl_is_probed_first_and_kept_when_it_works(monkeypatch, fake_gl, capsys):
    tried, works = fake_gl
    works.update({"osmesa", "egl"})
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert backend.select_gl_backend() == "osmesa"
    assert tried == ["osmesa"] and os.environ["PYOPENGL_PLATFORM"] == "osmesa"
    assert capsys.readouterr().err == ""


def test_a_set_mujoco_gl_that_fails_falls_back_with_a_note(monkeypatch, fake_gl, capsys):
    """A broken egl falls back to osmesa; the note names what failed (one line)."""
    tried, works = fake_gl
    works.add("osmesa")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert backend.select_gl_backend() == "osmesa"
    assert tried == ["egl", "osmesa"]  # egl is not probed twice
    assert os.environ["MUJOCO_GL"] == "osmesa"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("note: MUJOCO_GL=egl does not work here (no egl here)")


def test_bogus_mujoco_gl_on_the_command_line(tmp_path):
    """MUJOCO_GL=bogus (which MuJoCo itself rejects at import with a RuntimeError): a working
    back-end is used with a one-line note; where none works, one ``error:`` line and status 2."""
    from sledmj.io.solution import Solution

    case = pinned_gallop("individual_1_RotR")
    sol = tmp_path / "gallop.json"
    Solution(case.model, case.state0, 1, name=case.name).save(sol)
    out = tmp_path / "strip.png"
    env = dict(os.environ, MUJOCO_GL="bogus")
    res = subprocess.run([sys.executable, "-m", "sledmj.render", "--solution", str(sol), "--frames", "2",
                          "--out", str(out), "--width", "96", "--height", "64"],
                         capture_output=True, text=True, env=env, timeout=180)
    assert "Traceback" not in res.stderr
    if any(backend._probe(b) is None for b in backend.GL_BACKENDS):
        assert res.returncode == 0, res.stderr
        notes = [ln for ln in res.stderr.splitlines() if ln.startswith("note:")]
        assert len(notes) == 1 and "MUJOCO_GL=bogus does not work here" in notes[0]
        assert out.is_file() and out.stat().st_size > 1000
    else:
        assert res.returncode == 2
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: no offscreen OpenGL (MUJOCO_GL=bogus:")


def test_no_gl_at_all_is_one_error_line(tmp_path):
    """Every back-end broken (EGL without a vendor library, OSMesa missing or made to fail)."""
    env = dict(os.environ, MUJOCO_GL="bogus", __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "none.json"))
    code = ("import sys; from sledmj.render import backend; from sledmj.cli import render as cli; backend._probe = (lambda b, p=backend._probe: "
            "p(b) if b != 'osmesa' else 'disabled for the test'); sys.exit(cli.main(sys.argv[1:]))")
    res = subprocess.run([sys.executable, "-c", code, "--solution", str(tmp_path / "x.json"), "--out", str(tmp_path / "x.png")],
                         capture_output=True, text=True, env=env, timeout=180)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: no offscreen OpenGL (MUJOCO_GL=bogus:"), res.stderr
    assert "MUJOCO_GL=egl:" in lines[0] and "apt-get install" in lines[0]


def test_a_stance_at_the_start_is_refused_naming_the_leg():
    from sledmj.engines.mujoco import StanceAtStartError
    from sledmj.model import Schedule
    from sledmj.io.solution import Solution

    case = pinned_gallop("individual_1_RotR")
    T = 1.6
    # FR: liftoff (0.2) before touchdown (1.2) in the stride: in stance at the start apex
    sch = Schedule.from_array(np.array([[0.3, 0.7, 0.9, 1.3, 0.5, 0.9, 1.2, 0.2, T]]))
    with pytest.raises(StanceAtStartError, match=r"gallop: leg FR in stance at the start"):
        output.simulate_for_render(Solution(case.model, case.state0, 1, sch, name="gallop"))
    from sledmj.io.run import run_solution as run

    with pytest.raises(StanceAtStartError, match=r"gallop: leg FR in stance at the start"):
        run(Solution(case.model, case.state0, 1, sch, name="gallop"), engine="mujoco", mode="forward")


def test_strip_has_a_legend_row_with_every_limb_colour(painter_and_traj, tmp_path):
    import imageio.v2 as imageio

    from sledmj.figures.style import LIMB_COLORS

    painter, traj = painter_and_traj
    frames = paint.frames_at(painter, traj, output.strip_times(traj, 2))
    img = imageio.imread(output.write_strip(frames, tmp_path / "strip.png", ["a", "b"]))[..., :3].astype(int)
    assert img.shape[0] == H + 22 + output.LEGEND_PX
    key = img[-output.LEGEND_PX:]
    for limb, hexcol in LIMB_COLORS.items():
        rgb = np.array([int(hexcol[i:i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(key - rgb).max(axis=2) < 12).sum() > 20, limb


def test_bad_render_requests_are_one_line_before_simulating(tmp_path, capsys, monkeypatch):
    """Zero or negative sizes and counts, an unknown extension, an unwritable output and the
    solution itself as --out are refused by name (exit 2), before anything is simulated."""
    from sledmj.io.solution import Solution

    case = pinned_gallop("individual_1_RotR")
    sol = tmp_path / "gallop.json"
    Solution(case.model, case.state0, 1, name=case.name).save(sol)
    before = sol.read_bytes()
    monkeypatch.setattr(output, "simulate_for_render", lambda *a, **k: pytest.fail("simulated"))
    blocked = tmp_path / "file"
    blocked.write_text("")
    cases = {
        ("--frames", "0"): "--frames", ("--width", "0"): "--width", ("--height", "-3"): "--height",
        ("--fps", "0"): "--fps", ("--strides", "0"): "--strides",
        ("--out", str(tmp_path / "a.xyz")): "not a file type", ("--video", "--out", str(tmp_path / "a.png")): "not a file type",
        ("--out", str(blocked / "a.png")): "cannot write", ("--video", "--out", str(blocked / "a.mp4")): "cannot write",
        ("--out", str(sol)): "would be overwritten",
    }
    for extra, says in cases.items():
        argv = ["--solution", str(sol), *extra] + ([] if "--out" in extra else ["--out", str(tmp_path / "o.png")])
        assert cli_render.main(argv) == 2, extra
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and says in err[0], (extra, err)
        assert "MP4 encoder" not in err[0]
    assert sol.read_bytes() == before


def test_an_unwritable_video_is_an_error_not_a_missing_encoder(tmp_path, capsys):
    frames = [np.zeros((16, 16, 3), np.uint8)] * 3
    if output.mp4_encoder() is not None:
        pytest.skip("no MP4 encoder here")
    with pytest.raises(SledmjError, match="cannot write the video"):
        output.write_video(frames, "/proc/sledmj-test.mp4")
    assert "MP4 encoder" not in capsys.readouterr().err
