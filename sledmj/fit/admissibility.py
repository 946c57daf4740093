"""Admissibility: where a prescribed stride sequence breaks the event-driven mode's rules.

A solution of the prescribed events can have ``R = 0`` and still not be what the forward mode
(and a physics engine) would do. :func:`admissibility_violations` measures how far it is from
admissible (the rules of :func:`sledmj.validation.results.foot_below_ground` among them: a swing
foot must re-emerge above the ground ahead of its hip before its touchdown, and not dip again), :func:`friction_violations` how far its stance legs lean beyond the feet's friction
cone; the fitting cost weights them (:class:`sledmj.fit.terms.CostWeights`: ``admissibility``,
``friction``). :func:`sampled_jacobian` differentiates both exactly, from the state and its
sensitivity at the sample times (:mod:`sledmj.fit.sample_sens`; docs/derivatives.md, "the fit's
sampled terms").
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from sledmj.model import Model, Trajectory
from sledmj.model.kinematics import Geometry, foot_height, leg_angle_to_vertical, stance_length
from sledmj.model.layout import ALPHA, DZ, EVENT_LEG, LO, N_EVENTS, N_STATE, PITCH, T_STRIDE
from sledmj.model.system import L_B_CLAMP

#: Samples per stride of the admissibility check.
ADMISSIBILITY_SAMPLES = 100
#: Violation columns per sample: one per leg, then the apex (column :data:`APEX`).
N_VIOLATIONS = 5
APEX = 4

#: Foot-ground friction coefficient of the feet: the MuJoCo model's (``models/quad_load.xml``,
#: ``friction="2 0 0"``; :class:`sledmj.engines.mujoco.PhysicsSettings` ``friction``). The
#: analytic foot is pinned; a MuJoCo foot slips once its leg leans beyond it (the leg force is
#: along the leg, so a stance foot needs ``|F_t| / F_n = |tan psi|``).
FOOT_FRICTION = 2.0
#: The friction term penalises ``|tan psi|`` above ``FOOT_FRICTION - FRICTION_MARGIN``: the
#: quadratic penalty lets a fit lean ~1/weight beyond its threshold, and the samples between
#: events can miss the largest lean by a little; the margin keeps the result inside the cone.
FRICTION_MARGIN = 0.05
#: Samples per stride of the friction term, between the events. A stance leg leans most at its
#: ends (touchdown, liftoff), which the term takes exactly; the samples only watch the middle.
FRICTION_SAMPLES = 25
#: Friction entries per stride: each leg at every friction sample (0 in swing), then each leg's
#: lean at its own touchdown and liftoff (the ends of its stance).
N_FRICTION = 4 * FRICTION_SAMPLES + N_EVENTS

#: Height (model units) the foot of a swing run must reach, ahead of its hip, for the
#: re-emergence rule to be met: the quadratic penalty lets a fit stop ~1/weight short of its
#: threshold (the cold ``ind1-tranr-rotl`` fit stopped 7.3e-4 below the ground), and a forward run
#: needs the foot strictly above it; the margin keeps a fit's foot above the ground there.
REEMERGENCE_MARGIN = 1e-3

#: Height (model units) a swing foot armed between two samples (ahead of its hip above the
#: ground at the crossing ``psi = 0``, :func:`crossing_dips`) must keep after the crossing: a dip
#: closer to the ground than this, before a sample sees the foot ahead and above, is charged.
DIP_MARGIN = 1e-3

# kinds of a sampled entry (what :func:`sampled_jacobian` differentiates)
NONE, LENGTH, FOOT, SINK, LEAN, REEMERGE, CROSS = 0, 1, 2, 3, 4, 5, 6


def _geometry(geometry: Model | Mapping[str, float] | np.ndarray) -> Geometry:
    """The :class:`~sledmj.model.kinematics.Geometry` of a model, a ``{name: value}`` of every
    model parameter, or the analytic engine's constant array."""
    if isinstance(geometry, Model):
        return Geometry.of(geometry)
    if isinstance(geometry, Mapping):
        v = geometry
        k, kr = v["k"], v["k_r"]
        return Geometry(l=float(v["l"]), l_b=min(max(v["l_b"], L_B_CLAMP[0]), L_B_CLAMP[1]), H_L=float(v["H_L"]),
                        k_t=float(v["k_t"]), l_t=float(v["l_t"]), k_H=2 * k / (1 + 1 / kr), k_F=2 * k / (1 + kr))
    from sledmj.engines.analytic.dynamics import C_HL, C_KF, C_KH, C_KT, C_L, C_LB, C_LT

    c = np.asarray(geometry, dtype=float)
    return Geometry(l=c[C_L], l_b=c[C_LB], H_L=c[C_HL], k_t=c[C_KT], l_t=c[C_LT], k_H=c[C_KH], k_F=c[C_KF])


def admissibility_violations(traj: Trajectory, geometry: Model | Mapping[str, float] | np.ndarray, n_strides: int,
                             samples: int = ADMISSIBILITY_SAMPLES) -> np.ndarray:
    """Where a prescribed stride sequence breaks the event-driven (forward) mode's rules, per sample.

    Checked: a swing foot that has re-emerged ahead of the hip (docs/model.md section 5) and dips
    below the ground again before its prescribed touchdown (re-emerged at a sample, or between two
    samples at its crossing ahead of the hip, :func:`crossing_dips`), a swing run (liftoff to touchdown)
    whose foot is never ahead of the hip and above the ground at once (:func:`reemergence`), a
    stance leg longer than its rest length before its prescribed liftoff, or a torso already
    descending between the last liftoff and the stride-ending apex. ``traj`` needs a dense output;
    ``geometry`` gives the leg length and ``l_b`` (a :class:`Model`, ``{name: value}``, or the
    analytic engine's constants). Returns, on ``samples`` instants per stride,
    ``(strides * samples) x 5`` violations (4 legs, then the apex), raveled, 0 where admissible:
    the depth of the foot below ground, the re-emergence deficit (at one sample of the run), the
    cost of a run armed between the samples (one entry, at its dip's sample), the stretch of the
    stance leg, the downward speed.
    """
    return _admissibility(traj, geometry, n_strides, samples)[0]


def sample_fractions(samples: int = ADMISSIBILITY_SAMPLES) -> np.ndarray:
    """The stride fractions ``u`` of the samples (midpoints of ``samples`` equal parts)."""
    return (np.arange(samples) + 0.5) / samples


def sample_times(traj: Trajectory, n_strides: int, samples: int = ADMISSIBILITY_SAMPLES) -> np.ndarray:
    """Absolute times of the samples of each stride, ``start_k + u T_k`` (strides * samples)."""
    u = sample_fractions(samples)
    return np.concatenate([traj.stride_start[k] + u * traj.events[k, T_STRIDE] for k in range(n_strides)])


def _admissibility(traj, geometry, n_strides, samples):
    """(violations raveled, kinds of the same shape: :data:`LENGTH`, :data:`FOOT`, :data:`REEMERGE`,
    :data:`CROSS`, :data:`SINK` or :data:`NONE`, stride fractions of the entries' times: the
    sample's own, or a crossing's for a :data:`CROSS` entry and the dip's sample for a
    :data:`FOOT` entry of :func:`crossing_dips` placed in another slot)."""
    if traj.dense is None:
        raise ValueError("admissibility_violations needs a trajectory with dense output")
    n = n_strides
    u = sample_fractions(samples)
    times = sample_times(traj, n, samples)
    y = traj.dense(times)
    st = traj.dense.stance(times)
    geom = _geometry(geometry)
    l = geom.l
    out = np.zeros((times.size, N_VIOLATIONS))
    kinds = np.zeros((times.size, N_VIOLATIONS), dtype=np.int64)
    frac = np.repeat(np.tile(u, n)[:, None], N_VIOLATIONS, axis=1)
    idx = np.arange(times.size)
    for i in range(4):
        psi = leg_angle_to_vertical(y, i)
        h = foot_height(y, geom, i)
        stance = st[:, i]
        with np.errstate(divide="ignore", invalid="ignore"):
            length = stance_length(y, geom, i)
        out[:, i] = np.where(stance, np.maximum(length - l, 0.0), 0.0)
        kinds[:, i] = np.where(stance & (length > l), LENGTH, NONE)
        swing = ~stance
        start = swing & np.concatenate([[True], stance[:-1]])  # first sample of each swing run
        run_start = np.maximum.accumulate(np.where(start, idx, 0))
        armed_at = np.maximum.accumulate(np.where(swing & (psi > 0) & (h > 0), idx, -1))
        last = swing & np.concatenate([stance[1:], [False]])  # the sample just before a touchdown
        armed = swing & (armed_at >= run_start) & ~last
        out[:, i] += np.where(armed, np.maximum(-h, 0.0), 0.0)
        kinds[:, i] = np.where(armed & (h < 0), FOOT, kinds[:, i])
        for j, v in reemergence(psi, h, l, swing):  # a free slot: swing, and never a dip (docs)
            out[j, i] += v
            kinds[j, i] = REEMERGE if v > 0 else kinds[j, i]
        locate = _crossing_locator(traj, geom, i)
        for dip in crossing_dips(times, psi, h, swing, locate):
            _place_dip(dip, i, out, kinds, frac, times, traj, samples)
    for k in range(n):
        sl = slice(k * samples, (k + 1) * samples)
        T = traj.events[k, T_STRIDE]
        lo = np.mod(traj.events[k, list(LO)], T).max()
        tk = u * T
        after = (tk > lo) & (np.arange(samples) < samples - 1)
        out[sl, APEX] = np.where(after, np.maximum(-y[sl, DZ], 0.0), 0.0)
        kinds[sl, APEX] = np.where(after & (y[sl, DZ] < 0), SINK, NONE)
    bad = ~np.isfinite(out)
    out[bad] = 1.0
    kinds[bad] = NONE  # not differentiable: a constant 1
    return out.ravel(), kinds.ravel(), frac.ravel()


def reemergence_distance(psi: np.ndarray, h: np.ndarray, l: float,
                         margin: float = REEMERGENCE_MARGIN) -> np.ndarray:
    """How far a swing foot is from being re-emerged: ``max(0, -l sin psi) + max(0, margin - h)``.

    The foot at rest length sits ``l sin psi`` ahead of its hip and ``h`` above the ground; this is
    the L1 distance of that point to the quadrant ahead of the hip and ``margin`` above the ground
    (docs/derivatives.md section 7). Model units.
    """
    return np.maximum(-l * np.sin(psi), 0.0) + np.maximum(margin - h, 0.0)


def reemergence(psi: np.ndarray, h: np.ndarray, l: float, swing: np.ndarray,
                margin: float = REEMERGENCE_MARGIN) -> list[tuple[int, float]]:
    """``(sample, violation)`` of each swing run of one leg that ends in a touchdown.

    ``psi``, ``h``, ``swing`` are the leg's angle to the vertical, foot height and swing mask at
    consecutive samples. A run is the samples from a liftoff (or the start) to the sample before
    the next touchdown; the run after the last touchdown is not checked (as in
    :func:`sledmj.validation.results.foot_below_ground`). The violation is the smallest
    :func:`reemergence_distance` over the run, at the sample that has it: 0 exactly when some
    sample of the run has ``psi > 0`` and ``h >= margin`` (with ``margin = 0``: up to the boundary
    ``psi = 0`` or ``h = 0``, the validator's rule ``psi > 0 and h > 0`` at the samples).
    """
    d = reemergence_distance(psi, h, l, margin)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(swing, dtype=np.int8), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        if b < d.size:  # a touchdown follows
            j = a + int(np.argmin(d[a:b]))
            out.append((j, float(d[j])))
    return out


def crossing_dips(t: np.ndarray, psi: np.ndarray, h: np.ndarray, swing: np.ndarray, locate,
                  margin: float = REEMERGENCE_MARGIN, dip_margin: float = DIP_MARGIN) -> list[tuple]:
    """The swing runs of one leg armed between two samples, and what each costs.

    ``t``, ``psi``, ``h``, ``swing``: the samples' times, the leg's angle to the vertical, foot
    height and swing mask; ``locate(t0, t1)`` gives ``(t*, h*, in swing)``: the root of ``psi`` in
    ``[t0, t1]``, the foot's height there and whether the leg is in swing there. The forward mode
    arms a contact the moment the foot is ahead of its hip above the ground, which can happen
    between two samples: a run whose ``psi`` changes sign between samples ``j`` and ``j + 1`` (``j``
    from the stance sample before its liftoff: a foot that lifts off ahead of its hip and crosses
    behind it before the first swing sample is armed too) before any sample is ahead and above
    (``psi > 0``, ``h > 0``) crosses ahead of the hip at ``t*``; if ``h* > -margin`` there and the
    foot then comes within ``dip_margin`` of the ground (its lowest sample ``q`` in ``j + 1 ..``
    up to the first sample ahead of the hip ``dip_margin`` above the ground, the last sample before
    a touchdown left out as for the dips) it costs the cheaper way out: lower the crossing to
    ``-margin`` or lift the dip to ``dip_margin``, ``v = min(h* + margin, dip_margin - h_q)``.
    Returns ``(j, t*, h*, q, v, side)`` with ``side`` ``CROSS`` or ``FOOT`` (which part is the
    smaller), ``v > 0``. docs/derivatives.md section 7, "arming between the samples"."""
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(swing, dtype=np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        end = b - 1 if b < psi.size else b  # the sample before a touchdown is not a dip's
        armed = (psi[a:b] > 0) & (h[a:b] > 0)
        first = a + int(np.argmax(armed)) if armed.any() else b
        high = (psi[a:end] > 0) & (h[a:end] >= dip_margin)
        for j in range(max(a - 1, 0), min(first, end) - 1):  # from the stance sample before a liftoff
            if (psi[j] > 0) == (psi[j + 1] > 0) or max(h[j], h[j + 1]) < -margin - 0.05:
                continue
            later = np.flatnonzero(high[j + 1 - a:])
            stop = j + 1 + int(later[0]) if later.size else end
            if stop <= j + 1:
                continue
            q = j + 1 + int(np.argmin(h[j + 1:stop]))
            if h[q] >= dip_margin:
                continue
            ts, hs, in_swing = locate(t[j], t[j + 1])
            if not (hs > -margin and in_swing):  # (a crossing before the liftoff is the stance leg's)
                continue
            vc, vd = hs + margin, dip_margin - h[q]
            out.append((j, ts, hs, q, float(min(vc, vd)), CROSS if vc <= vd else FOOT))
    return out


def _crossing_locator(traj: Trajectory, geom: Geometry, leg: int):
    """``locate(t0, t1) -> (t*, h*, in swing)`` of :func:`crossing_dips` on ``traj``'s dense
    output (the root of ``psi`` to 1e-14, by Brent's method)."""
    from scipy.optimize import brentq

    def psi_at(tt: float) -> float:
        return float(leg_angle_to_vertical(traj.dense(np.array([tt])), leg)[0])

    def locate(t0: float, t1: float) -> tuple[float, float]:
        p0, p1 = psi_at(t0), psi_at(t1)
        if p0 == 0.0 or p1 == 0.0 or p0 * p1 > 0:
            ts = t0 if p0 == 0.0 else t1
        else:
            ts = brentq(psi_at, t0, t1, xtol=1e-14, rtol=4 * np.finfo(float).eps, maxiter=200)
        at = np.array([ts])
        return float(ts), float(foot_height(traj.dense(at), geom, leg)[0]), not bool(traj.dense.stance(at)[0, leg])

    return locate


def _place_dip(dip: tuple, leg: int, out: np.ndarray, kinds: np.ndarray, frac: np.ndarray, times: np.ndarray,
               traj: Trajectory, samples: int) -> None:
    """Enter a :func:`crossing_dips` entry in a free slot of leg ``leg``'s column (one with no
    entry) of the stride its time is in: the dip's sample ``q`` if free, else another sample of that
    stride, with the entry's stride fraction in ``frac``."""
    j, ts, hs, q, v, side = dip
    k = q // samples
    t_row = ts if side == CROSS else times[q]
    col_k = slice(k * samples, (k + 1) * samples)
    free = np.flatnonzero((kinds[col_k, leg] == NONE) & (out[col_k, leg] == 0.0)) + k * samples
    if kinds[q, leg] == NONE and out[q, leg] == 0.0:
        slot = q
    elif free.size:
        slot = int(free[np.argmin(np.abs(free - q))])
    else:  # every slot of the stride taken (not met): charge it on q's
        slot = q
    out[slot, leg] += v
    kinds[slot, leg] = side
    frac[slot, leg] = (t_row - traj.stride_start[k]) / traj.events[k, T_STRIDE]


def friction_violations(traj: Trajectory, n_strides: int, samples: int = FRICTION_SAMPLES, *,
                        mu: float = FOOT_FRICTION - FRICTION_MARGIN) -> np.ndarray:
    """How far each stance leg leans beyond the friction cone ``|tan psi| <= mu``, per entry.

    Per stride, ``4 samples + 8`` entries (:data:`N_FRICTION` by default): ``max(0, |tan psi_i| - mu)``
    of each leg ``i`` in stance at each sample (``samples x 4``, 0 in swing), then of each event's leg
    at that event (its touchdown or liftoff, the ends of its stance; ``layout`` event order).
    ``traj`` needs a dense output.
    """
    return _friction(traj, n_strides, samples, mu)[0]


def event_times(traj: Trajectory, n_strides: int) -> np.ndarray:
    """(strides x 8) absolute times of each stride's events, ``start_k + mod(tau_e, T_k)``."""
    ev = traj.events[:n_strides]
    return traj.stride_start[:n_strides, None] + np.mod(ev[:, :N_EVENTS], ev[:, T_STRIDE:T_STRIDE + 1])


def _friction(traj, n_strides, samples, mu):
    """(violations, kinds (:data:`LEAN` or :data:`NONE`), legs) of :func:`friction_violations`."""
    if traj.dense is None:
        raise ValueError("friction_violations needs a trajectory with dense output")
    n = n_strides
    times = sample_times(traj, n, samples)
    y = traj.dense(times)
    st = traj.dense.stance(times).astype(bool)
    lean = np.abs(np.tan(np.column_stack([leg_angle_to_vertical(y, i) for i in range(4)])))
    sampled = np.where(st, np.maximum(lean - mu, 0.0), 0.0).reshape(n, samples * 4)
    te = event_times(traj, n)
    ye = traj.dense(te.ravel())
    at = np.abs(np.tan([leg_angle_to_vertical(ye[j], EVENT_LEG[j % N_EVENTS]) for j in range(ye.shape[0])]))
    at = np.maximum(np.asarray(at, dtype=float) - mu, 0.0).reshape(n, N_EVENTS)
    out = np.hstack([sampled, at]).ravel()
    legs = np.tile(np.concatenate([np.tile(np.arange(4), samples), list(EVENT_LEG)]), n)
    bad = ~np.isfinite(out)
    kinds = np.where((out > 0) & ~bad, LEAN, NONE)
    out[bad] = 1.0  # not differentiable: a constant 1
    return out, kinds, legs


def entry_gradient(kind: int, leg: int, y: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(d/dy, d/dc)`` (16, N_CONST) of one sampled entry of ``kind`` at the state ``y`` (the
    engine's constants ``c``); the ``max(0, .)`` is active (the entry is positive)."""
    from sledmj.engines.analytic import jacobians as jac

    gy = np.zeros(N_STATE)
    gc = np.zeros(jac.NZ - N_STATE)
    if kind == SINK:  # -dz
        gy[DZ] = -1.0
        return gy, gc
    psi = y[ALPHA[leg]] + y[PITCH]
    dpsi = np.zeros(N_STATE)
    dpsi[ALPHA[leg]] = dpsi[PITCH] = 1.0
    if kind == LEAN:  # |tan psi| - mu
        t = math.tan(psi)
        return math.copysign(1.0 + t * t, t) * dpsi, gc
    g = np.empty(jac.NZ)
    jac.foot_height_grad(np.ascontiguousarray(y, dtype=float), c, leg, g)  # h_att - l cos psi
    if kind == FOOT:  # -(h_att - l cos psi)
        return -g[:N_STATE], -g[N_STATE:]
    l = c[jac.I_L - N_STATE]
    cp, sp = math.cos(psi), math.sin(psi)
    if kind == REEMERGE:  # max(0, -l sin psi) + max(0, margin - h), each part where it is positive
        if sp < 0:
            gy -= l * cp * dpsi
            gc[jac.I_L - N_STATE] -= sp
        if _attachment(y, c, leg) - l * cp < REEMERGENCE_MARGIN:
            gy -= g[:N_STATE]
            gc -= g[N_STATE:]
        return gy, gc
    # LENGTH: h_att / cos psi - l, with grad h_att = grad foot height + grad (l cos psi)
    gh = g.copy()
    gh[:N_STATE] -= l * sp * dpsi
    gh[jac.I_L] += cp
    h_att = _attachment(y, c, leg)
    full = gh / cp
    full[:N_STATE] += h_att * sp / cp**2 * dpsi
    full[jac.I_L] -= 1.0
    return full[:N_STATE], full[N_STATE:]


def crossing_gradient(leg: int, y: np.ndarray, rate: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(d/dy, d/dc)`` of a :data:`CROSS` entry ``h(t*) + margin``, ``t*`` the root of
    ``psi = a_i + th`` near the state ``y`` (its rate ``f``): ``grad h - (grad h . f / grad psi . f)
    grad psi`` in ``y`` (the implicit function ``psi(y(t*)) = 0`` moves ``t*`` by
    ``-grad psi . dy / grad psi . f``; the row is then the same whatever time the state's
    derivative ``dy`` is taken at fixed), ``grad_c h`` in ``c`` (``psi`` has none)."""
    from sledmj.engines.analytic import jacobians as jac

    g = np.empty(jac.NZ)
    jac.foot_height_grad(np.ascontiguousarray(y, dtype=float), c, leg, g)
    dpsi = np.zeros(N_STATE)
    dpsi[ALPHA[leg]] = dpsi[PITCH] = 1.0
    gh = g[:N_STATE]
    return gh - (gh @ rate) / (dpsi @ rate) * dpsi, g[N_STATE:].copy()


def _attachment(y: np.ndarray, c: np.ndarray, leg: int) -> float:
    """Height of leg ``leg``'s hip attachment (the engine's ``attachment_height``)."""
    from sledmj.engines.analytic.dynamics import attachment_height

    return float(attachment_height(np.ascontiguousarray(y, dtype=float), c, leg))


def sampled_jacobian(states, kinds: np.ndarray, legs: np.ndarray, dlocal: np.ndarray) -> np.ndarray:
    """(m x G) exact derivatives of ``m`` active sampled entries with respect to ``[y0 | p | tau]``.

    ``states`` is a :class:`sledmj.fit.sample_sens.SampleStates` at the entries' times;
    ``kinds``, ``legs`` say what each entry is; ``dlocal`` (m x G) is the derivative of each
    entry's time within its stride (``u dT_k`` for a sample at fraction ``u``, ``d mod(tau_e, T_k)``
    for an event row). Each row is ``grad_y v . (S(t) + f(y(t)) dlocal) + grad_c v . dc/dp``.
    """
    m, G = dlocal.shape
    P = states.dc_dp.shape[1]
    out = np.zeros((m, G))
    for j in range(m):
        if int(kinds[j]) == CROSS:
            gy, gc = crossing_gradient(int(legs[j]), states.y[j], states.rate[j], states.c)
        else:
            gy, gc = entry_gradient(int(kinds[j]), int(legs[j]), states.y[j], states.c)
        out[j] = gy @ states.dy[j] + (gy @ states.rate[j]) * dlocal[j]
        out[j, N_STATE:N_STATE + P] += gc @ states.dc_dp
    return out
