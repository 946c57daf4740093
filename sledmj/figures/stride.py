"""Figures of a simulated stride sequence: body motion, forces, swing legs, a stick-figure strip.

Every plot helper takes ``ax=None``, draws into it and returns it (lmfit style); the composite
:func:`stride_figure` lays them out in ``fig=None`` and returns the figure. The geometry comes
from :mod:`sledmj.model.kinematics`, so any engine's trajectory is drawn the same way. Colours come from :mod:`sledmj.figures.style`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from sledmj.figures.style import LIMB_COLORS, figure_axes, new_axes
from sledmj.model import LEG_TO_LIMB, LEGS, Model, Trajectory
from sledmj.model import kinematics as K
from sledmj.model import layout as L

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sledmj.fit.scores import Target

def _color(leg: str) -> str:
    return LIMB_COLORS[LEG_TO_LIMB[leg]]


def _label(leg: str) -> str:
    return f"{LEG_TO_LIMB[leg]} ({leg})"


def _uniform(traj: Trajectory, n: int = 600) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(traj.t[0], traj.t[-1], n)
    return t, traj.sample(t)


def _stride_lines(ax: "Axes", traj: Trajectory) -> None:
    for s in traj.stride_start[1:]:
        ax.axvline(s, color="0.6", lw=0.8, ls=":")


def plot_body(traj: Trajectory, *, ax: "Axes | None" = None) -> "Axes":
    """Torso height ``z`` and pitch over time (pitch on a twin axis, degrees)."""
    ax = ax or new_axes()
    t, y = _uniform(traj)
    ax.plot(t, y[:, L.Z], color="k", label="z (CoM height)")
    ax.set_ylabel("z [l0]")
    ax2 = ax.twinx()
    ax2.plot(t, np.degrees(y[:, L.PITCH]), color="0.45", ls="--", label="pitch")
    ax2.set_ylabel("pitch [deg]", color="0.35")
    _stride_lines(ax, traj)
    ax.set_title("Torso height and pitch")
    lines = ax.get_lines()[:1] + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=7, frameon=False)
    return ax


def dense_leg_forces(model: Model, traj: Trajectory, n: int = 800) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, leg force (n x 4), stance (n x 4)) on a fine uniform grid, from sampled states.

    Leg forces are a function of the state and the contact configuration (docs/model.md section 5),
    so any engine's trajectory can be drawn smoothly (:func:`sledmj.model.kinematics.leg_force`);
    stance comes from the trajectory's samples.
    """
    t = np.linspace(traj.t[0], traj.t[-1], n)
    y = traj.sample(t)
    k = np.clip(np.searchsorted(traj.t, t, side="right") - 1, 0, len(traj.t) - 1)
    stance = traj.stance[k].astype(bool)
    g = K.Geometry.of(model)
    lf = np.column_stack([np.where(stance[:, i], K.leg_force(y, g, i), 0.0) for i in range(len(LEGS))])
    return t, lf, stance


def plot_leg_forces(traj: Trajectory, model: Model | None = None, *, ax: "Axes | None" = None) -> "Axes":
    """Force along each leg (positive = compressed) in units of body weight."""
    ax = ax or new_axes()
    if model is not None:
        t, lf, st = dense_leg_forces(model, traj)
    else:
        t, lf, st = traj.t, traj.leg_force, traj.stance
    for i, leg in enumerate(LEGS):
        ax.plot(t, np.where(st[:, i], lf[:, i], np.nan), color=_color(leg), label=_label(leg), lw=1.4)
    ax.axhline(0, color="0.7", lw=0.6)
    _stride_lines(ax, traj)
    ax.set_ylabel("leg force [m g]")
    ax.set_title("Leg forces")
    ax.legend(fontsize=7, ncol=2, frameon=False)
    return ax


def plot_tension(traj: Trajectory, target: "Target | None" = None, *, ax: "Axes | None" = None) -> "Axes":
    """Tugline tension; with a ``target``, the experimental mean (and SD band) on each stride."""
    ax = ax or new_axes()
    t, _ = _uniform(traj)
    ax.plot(t, traj.tension_at(t), color="k", lw=1.5, label="simulation")
    if target is not None:
        for n in range(min(target.n_strides, traj.n_strides)):
            g = np.asarray(target.grids[n])
            tt = traj.stride_start[n] + g * traj.events[n, L.T_STRIDE]
            m = np.asarray(target.force[n])
            ax.plot(tt, m, color="#CC3311", lw=1.2, ls="--", label="experiment (mean)" if n == 0 else None)
            if target.force_sd is not None:
                sd = np.asarray(target.force_sd[n])
                ax.fill_between(tt, m - sd, m + sd, color="#CC3311", alpha=0.18, lw=0, label="± SD" if n == 0 else None)
    _stride_lines(ax, traj)
    ax.set_ylabel("tension [m g]")
    ax.set_title("Tugline tension")
    ax.legend(fontsize=7, frameon=False)
    return ax


def plot_swing_rates(traj: Trajectory, *, ax: "Axes | None" = None) -> "Axes":
    """Leg angular velocities: solid in swing (a near-sinusoid set by its stiffness), faint in stance."""
    ax = ax or new_axes()
    for i, leg in enumerate(LEGS):
        w = traj.states[:, L.DALPHA[i]]
        ax.plot(traj.t, np.where(traj.stance[:, i], np.nan, w), color=_color(leg), lw=1.4, label=_label(leg))
        ax.plot(traj.t, np.where(traj.stance[:, i], w, np.nan), color=_color(leg), lw=0.8, alpha=0.35)
    _stride_lines(ax, traj)
    ax.set_ylabel("dalpha/dt [rad / sqrt(l0/g)]")
    ax.set_xlabel("time [sqrt(l0/g)]")
    ax.set_title("Leg angular velocities (bold: swing)")
    ax.legend(fontsize=7, ncol=2, frameon=False)
    return ax


def leg_geometry(model: Model, y: np.ndarray, stance: Sequence[bool]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(attachment, foot) points of each leg at state ``y``; stance feet on the ground."""
    g = K.Geometry.of(model)
    out = []
    for i in range(len(LEGS)):
        p = np.array(K.attachment_point(y, g, i), dtype=float)
        psi = float(K.leg_angle_to_vertical(y, i))
        length = p[1] / np.cos(psi) if stance[i] else g.l
        out.append((p, p + length * np.array([np.sin(psi), -np.cos(psi)])))
    return out


def plot_stick_strip(model: Model, traj: Trajectory, *, frames: int = 9, ax: "Axes | None" = None) -> "Axes":
    """Stick figures of torso, legs and tugline at ``frames`` instants across the sequence."""
    ax = ax or new_axes(10, 2.5)
    times = np.linspace(traj.t[0], traj.t[-1], frames)
    y = traj.sample(times)
    idx = np.clip(np.searchsorted(traj.t, times, side="right") - 1, 0, len(traj.t) - 1)
    g = K.Geometry.of(model)
    spacing = 2.1
    for k, (yy, i) in enumerate(zip(y, idx)):
        dx = k * spacing - yy[L.X]  # lay the frames side by side
        hip = np.array(K.attachment_point(yy, g, LEGS.index("BL")), dtype=float)
        sh = np.array(K.attachment_point(yy, g, LEGS.index("FL")), dtype=float)
        ax.plot([hip[0] + dx, sh[0] + dx], [hip[1], sh[1]], color="0.15", lw=4, solid_capstyle="round")
        for j, (a, b) in enumerate(leg_geometry(model, yy, traj.stance[i])):
            leg = LEGS[j]
            ax.plot([a[0] + dx, b[0] + dx], [a[1], b[1]], color=_color(leg), lw=2.2 if traj.stance[i, j] else 1.2,
                    alpha=1.0 if traj.stance[i, j] else 0.55, ls="-" if traj.stance[i, j] else "--")
        # tugline towards the load (drawn 0.6 l0 long, shaded by tension)
        x0, z0 = yy[L.X], yy[L.Z]
        d = np.array([yy[L.X_LOAD] - x0, g.H_L - z0])
        d = d / np.linalg.norm(d)
        taut = traj.tension_at([times[k]])[0] > 0
        ax.plot([x0 + dx, x0 + dx + 0.6 * d[0]], [z0, z0 + 0.6 * d[1]], color="#CC3311" if taut else "0.6",
                lw=1.0, ls="-" if taut else ":")
        ax.text(k * spacing, -0.12, f"t={times[k]:.2f}", ha="center", fontsize=6, color="0.4")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_ylim(-0.25, 1.35)
    ax.axis("off")
    ax.set_title("Stick figures across the sequence: stance legs solid, swing legs dashed at rest length\n"
                 "(a massless swing leg passes below the ground mid-swing, docs/model.md section 5); tugline red when taut",
                 fontsize=8)
    return ax


def stride_figure(model: Model, traj: Trajectory, target: "Target | None" = None, *, title: str = "",
                  fig: "Figure | None" = None) -> "Figure":
    """The four time panels and the stick-figure strip of a simulated sequence, in ``fig`` (a new
    figure when None)."""
    fig, axes = figure_axes(fig, 10, 10.5, 5, 1, gridspec_kw={"height_ratios": [1, 1, 1, 1.2, 0.8]})
    plot_body(traj, ax=axes[0])
    plot_leg_forces(traj, model, ax=axes[1])
    plot_tension(traj, target, ax=axes[2])
    plot_swing_rates(traj, ax=axes[3])
    for a in axes[1:4]:
        a.sharex(axes[0])
    plot_stick_strip(model, traj, ax=axes[4])
    if title:
        fig.suptitle(title)
    return fig
