"""The right-hand side of the quadruped-load model (docs/model.md section 5), compiled with numba.

Everything here works on flat arrays for speed; the named objects live in :mod:`sledmj.model`
and :func:`pack_constants` is the one place that maps them to these arrays.

State ``y`` (16): ``x, dx, z, dz, th, dth, a_BL, da_BL, a_FL, da_FL, a_BR, da_BR, a_FR, da_FR,
x_L, dx_L``. Constants ``c`` (:data:`N_CONST`): see the ``C_*`` indices. Per-leg arrays, legs
``BL, FL, BR, FR``: ``stance`` (1 = on the ground) and ``ksw`` (swing stiffness in use).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from typing import Mapping

from sledmj.model import Model
from sledmj.model import layout as L
from sledmj.model.kinematics import Geometry
from sledmj.model.system import L_B_CLAMP

C_KH, C_KF, C_J, C_L, C_LB, C_ML, C_KT, C_LT, C_FRIC, C_THS, C_HL, C_CONSISTENT = range(12)
N_CONST = 12

#: +1 for fore legs (shoulder ahead of the CoM), -1 for hind legs; legs BL, FL, BR, FR.
SIDE = np.array([-1.0, 1.0, -1.0, 1.0])


def pack_constants(model: Model) -> np.ndarray:
    """The constant array ``c`` of the right-hand side, from a :class:`Model`."""
    return constants_from_values(model.params.valuesdict(), swing=model.options.swing, friction=model.options.friction)


def constants_from_values(v: Mapping[str, float], *, swing: str = "authors", friction: str = "authors") -> np.ndarray:
    """``c`` from plain ``{name: value}`` (the fast path of solvers); same rules as :class:`Model`."""
    kr = v["k_r"]
    k = v["k"]
    c = np.empty(N_CONST)
    c[C_KH] = 2 * k / (1 + 1 / kr)
    c[C_KF] = 2 * k / (1 + kr)
    c[C_J] = v["J"]
    c[C_L] = v["l"]
    c[C_LB] = min(max(v["l_b"], L_B_CLAMP[0]), L_B_CLAMP[1])
    c[C_ML] = v["M_L"]
    c[C_KT] = v["k_t"]
    c[C_LT] = v["l_t"]
    fr = v["mu"] * math.cos(v["theta_s"])
    c[C_FRIC] = fr * v["M_L"] if friction == "scaled" else fr
    c[C_THS] = v["theta_s"]
    c[C_HL] = v["H_L"]
    c[C_CONSISTENT] = 1.0 if swing == "consistent" else 0.0
    return c


def geometry_from_constants(c: np.ndarray) -> Geometry:
    """The :class:`~sledmj.model.kinematics.Geometry` held in the constant array ``c``."""
    return Geometry(l=float(c[C_L]), l_b=float(c[C_LB]), H_L=float(c[C_HL]), k_t=float(c[C_KT]),
                    l_t=float(c[C_LT]), k_H=float(c[C_KH]), k_F=float(c[C_KF]))


@njit(cache=True, inline="always")
def _arm(c, i):
    """(s_i, l_i): side sign and CoM-to-attachment distance of leg i."""
    if i == 0 or i == 2:
        return -1.0, c[C_LB]
    return 1.0, 1.0 - c[C_LB]


@njit(cache=True)
def tug_tension(y, c):
    """(f_t, cos phi_t, sin phi_t): tugline tension and the direction from the load point to the CoM."""
    rx = y[L.X] - y[L.X_LOAD]
    rz = y[L.Z] - c[C_HL]
    d = math.sqrt(rx * rx + rz * rz)
    if d <= 0.0:
        return 0.0, 1.0, 0.0
    ft = c[C_KT] * (d - c[C_LT]) if d > c[C_LT] else 0.0
    return ft, rx / d, rz / d


@njit(cache=True)
def attachment_height(y, c, i):
    s, li = _arm(c, i)
    return y[L.Z] + s * li * math.sin(y[L.PITCH])


@njit(cache=True)
def foot_height(y, c, i):
    """Height of leg i's foot at rest length: ``h_i - l cos(alpha_i + theta)`` (docs/model.md section 6)."""
    return attachment_height(y, c, i) - c[C_L] * math.cos(y[L.ALPHA[i]] + y[L.PITCH])


@njit(cache=True)
def stance_length(y, c, i):
    """Actual length of stance leg i: ``h_i / cos(alpha_i + theta)``."""
    return attachment_height(y, c, i) / math.cos(y[L.ALPHA[i]] + y[L.PITCH])


@njit(cache=True)
def leg_force(y, c, i):
    """Force along stance leg i, ``k_i (l - L)`` (positive when compressed; not clipped)."""
    k = c[C_KH] if (i == 0 or i == 2) else c[C_KF]
    return k * (c[C_L] - stance_length(y, c, i))


@njit(cache=True)
def stance_rate(y, c, i):
    """The foot-fixed angular rate of leg i: ``-(v_hip . e_t) / L - theta'``."""
    s, li = _arm(c, i)
    th, dth = y[L.PITCH], y[L.DPITCH]
    psi = y[L.ALPHA[i]] + th
    vhx = y[L.DX] - s * li * dth * math.sin(th)
    vhz = y[L.DZ] + s * li * dth * math.cos(th)
    length = attachment_height(y, c, i) / math.cos(psi)
    return -(vhx * math.cos(psi) + vhz * math.sin(psi)) / length - dth


@njit(cache=True)
def rhs(y, c, stance, ksw, dy):
    """Write ``dy/dt`` into ``dy``."""
    th, dth = y[L.PITCH], y[L.DPITCH]
    sth, cth = math.sin(th), math.cos(th)
    ft, cphi, sphi = tug_tension(y, c)
    fx = 0.0
    fz = 0.0
    tau = 0.0
    for i in range(4):
        if stance[i]:
            s, li = _arm(c, i)
            psi = y[L.ALPHA[i]] + th
            f = leg_force(y, c, i)
            fx -= f * math.sin(psi)
            fz += f * math.cos(psi)
            tau += s * f * li * math.cos(y[L.ALPHA[i]])
    ddth = tau / c[C_J]
    ths = c[C_THS]
    ddx = fx + math.sin(ths) - ft * cphi
    ddz = fz - math.cos(ths) - ft * sphi
    dy[L.X] = y[L.DX]
    dy[L.DX] = ddx
    dy[L.Z] = y[L.DZ]
    dy[L.DZ] = ddz
    dy[L.PITCH] = dth
    dy[L.DPITCH] = ddth
    dy[L.X_LOAD] = y[L.DX_LOAD]
    dy[L.DX_LOAD] = (ft * cphi - c[C_FRIC]) / c[C_ML]
    if c[C_CONSISTENT] != 0.0:
        sfx = fx - ft * cphi
        sfz = fz - ft * sphi
    else:
        sfx = fx
        sfz = fz
    l = c[C_L]
    for i in range(4):
        s, li = _arm(c, i)
        a = y[L.ALPHA[i]]
        da = y[L.DALPHA[i]]
        psi = a + th
        cpsi, spsi = math.cos(psi), math.sin(psi)
        dy[L.ALPHA[i]] = da
        if stance[i]:
            vhx = y[L.DX] - s * li * dth * sth
            vhz = y[L.DZ] + s * li * dth * cth
            ahx = ddx + s * li * (-ddth * sth - dth * dth * cth)
            ahz = ddz + s * li * (ddth * cth - dth * dth * sth)
            length = (y[L.Z] + s * li * sth) / cpsi
            dpsi = da + dth
            ddpsi = (-(ahx * cpsi + ahz * spsi) + 2.0 * dpsi * (vhx * spsi - vhz * cpsi)) / length
            dy[L.DALPHA[i]] = ddpsi - ddth
        else:
            dy[L.DALPHA[i]] = -(
                ddth
                + s * ddth * li * math.sin(a) / l
                + (sfx * cpsi + sfz * spsi) / l
                + ksw[i] * a / (l * l)
                - s * dth * dth * li * math.cos(a) / l
            )
