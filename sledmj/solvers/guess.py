"""The physics-built initial guess of a periodic stride (:func:`initial_guess`), from a template's
timing, duration and tugline force and the model's parameters alone; re-exported by
:mod:`sledmj.solvers.periodic`."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from sledmj.model import LEGS, Model, Schedule, State
from sledmj.model.layout import LO, TD
from sledmj.model.legs import IS_HIND

__all__ = ["initial_guess"]


def initial_guess(model: Model, timing: Sequence[float], duration: float, *, force_mean: float | None = None) -> tuple[State, Schedule]:
    """An apex state and schedule for ``timing`` (anatomical stride fractions) and ``duration``.

    Built from physics with the model's parameters (no fitted values):

    * events: the template's timing times its duration;
    * leg sweep: a leg at rest length ``l`` touches down at ``psi0`` ahead and leaves at ``psi0``
      behind; the stance legs must carry the weight over the stride, ``sum_i k_i l (1 - cos psi0)
      (2/pi) t_stance,i = T cos(theta_s)`` (half-sine force of a spring compressed by the chord),
      which gives ``psi0``; the hip covers ``2 l sin(psi0)`` in a mean stance: ``dx``;
    * apex height: touchdown height ``l cos(psi0)`` plus the ballistic rise over half of the
      longest aerial phase;
    * swing legs: half a cosine from ``-psi0`` at the previous liftoff to ``+psi0`` at touchdown
      (a swing that reverses smoothly at both ends) gives each leg's angle and rate at the apex;
    * load: behind the torso on a line stretched to carry the mean tension (``force_mean``, or
      the load friction if not given), moving at the torso's speed.
    """
    p = model.params
    T = float(duration)
    schedule = Schedule.from_normalised_timing(np.asarray(timing, dtype=float), np.array([T]))
    ev = np.mod(schedule.events[0], T)
    l = p.value("l")
    ths = p.value("theta_s")
    k_h, k_f = model.leg_stiffness()
    ts = np.array([(ev[LO[i]] - ev[TD[i]]) % T for i in range(4)])
    ksum = sum((k_h if IS_HIND[i] else k_f) * ts[i] for i in range(4))
    cos_psi0 = 1.0 - math.pi * T * math.cos(ths) / (2.0 * l * ksum)
    psi0 = math.acos(min(max(cos_psi0, math.cos(1.2)), math.cos(0.15)))
    dx = 2.0 * l * math.sin(psi0) / float(np.mean(ts))
    # longest aerial phase: the largest gap between consecutive liftoff and touchdown of any leg
    stance = np.zeros(2000, dtype=bool)
    grid = np.arange(2000) * T / 2000
    for i in range(4):
        td, lo = ev[TD[i]], ev[LO[i]]
        stance |= ((grid - td) % T) < ((lo - td) % T)
    air = ~stance
    longest = 0
    run = 0
    for a in np.concatenate([air, air]):
        run = run + 1 if a else 0
        longest = max(longest, min(run, air.size))
    t_air = longest * T / 2000
    z = l * math.cos(psi0) + math.cos(ths) * t_air**2 / 8.0
    values: dict[str, float] = {"x": 0.0, "dx": dx, "z": z, "dz": 0.0, "pitch": 0.0, "dpitch": 0.0}
    for i, leg in enumerate(LEGS):
        td, lo = ev[TD[i]], ev[LO[i]]
        t_lo = lo - T if lo > td else lo  # the liftoff before this stride's touchdown
        if lo < td:  # stance wraps: in stance at the apex; put the leg on the foot-fixed line
            frac = (0.0 - (td - T)) / ((lo - td) % T)
            values[f"alpha_{leg}"] = psi0 * (1 - 2 * frac)
            values[f"dalpha_{leg}"] = -2 * psi0 / ((lo - td) % T)
            continue
        # half a cosine from -psi0 at the previous liftoff to +psi0 at touchdown
        ph = math.pi * (0.0 - t_lo) / (td - t_lo)
        values[f"alpha_{leg}"] = -psi0 * math.cos(ph)
        values[f"dalpha_{leg}"] = psi0 * math.pi / (td - t_lo) * math.sin(ph)
    f_mean = model.load_friction() if force_mean is None else float(force_mean)
    d = p.value("l_t") + max(f_mean, 0.0) / p.value("k_t")
    dzl = z - p.value("H_L")
    values["x_load"] = -math.sqrt(max(d * d - dzl * dzl, 0.01))
    values["dx_load"] = dx
    return State.from_mapping(values), schedule
