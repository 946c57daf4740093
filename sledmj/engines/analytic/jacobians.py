"""Hand-derived Jacobians of the analytic engine's right-hand side, events and resets (numba).

The derivatives are written out by hand from the formulas of :mod:`.dynamics` (see
``docs/derivatives.md`` for the derivation); there is no finite difference and no automatic
differentiation here. Every gradient is taken with respect to the combined vector
``z = (y, c)`` (:data:`NZ` entries: the state as named in :mod:`sledmj.model.layout`, then ``c``
at offset :data:`OFF_C`); the swing stiffnesses enter only the swing rows, linearly, and get
their own (state x 4) block.

Non-smooth points of the model and what is returned there:

* tugline slack (``d <= l_t``): tension and all its derivatives are 0 (the one-sided derivative
  from the slack side); at ``d = l_t`` the tension is continuous but its gradient jumps;
* the ``l_b`` clamp acts in :func:`.dynamics.constants_from_values`, before ``c``: the chain rule
  to the named ``l_b`` (in :mod:`.sensitivity`) gives 0 outside the clamp;
* ``c[C_CONSISTENT]`` is a switch, not a number: its column is always 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sledmj.engines.analytic.dynamics import (
    C_CONSISTENT, C_FRIC, C_HL, C_J, C_KF, C_KH, C_KT, C_L, C_LB, C_LT, C_ML, C_THS, N_CONST, _arm,
    attachment_height,
)
from sledmj.model import layout as L

NY = L.N_STATE
OFF_C = NY
NZ = NY + N_CONST
I_L = OFF_C + C_L
I_LB = OFF_C + C_LB


@njit(cache=True, inline="always")
def tug_vector(y, c):
    """(r_x, r_z, d): the vector from the tugline's load point to the CoM, and its length."""
    rx = y[L.X] - y[L.X_LOAD]
    rz = y[L.Z] - c[C_HL]
    return rx, rz, math.sqrt(rx * rx + rz * rz)


@njit(cache=True)
def tension_grad(y, c, g):
    """Tugline tension ``f_t`` and its gradient ``g`` (NZ) w.r.t. ``(y, c)``; 0 when slack."""
    g[:] = 0.0
    rx, rz, d = tug_vector(y, c)
    if d <= 0.0 or d <= c[C_LT]:
        return 0.0
    kt = c[C_KT]
    cp, sp = rx / d, rz / d
    g[L.X] = kt * cp
    g[L.X_LOAD] = -kt * cp
    g[L.Z] = kt * sp
    g[OFF_C + C_HL] = -kt * sp
    g[OFF_C + C_KT] = d - c[C_LT]
    g[OFF_C + C_LT] = -kt
    return kt * (d - c[C_LT])


@njit(cache=True)
def _tension_xz_grad(y, c, gx, gz, tmode):
    """``(T_x, T_z) = f_t (cos phi, sin phi)`` and their gradients (NZ each).

    ``tmode``: -1 the tugline's own state, 0 taken slack, 1 taken taut (the smooth continuation
    of the taut branch: used on a piece of a step known to lie on one side of the kink)."""
    gx[:] = 0.0
    gz[:] = 0.0
    rx, rz, d = tug_vector(y, c)
    if d <= 0.0 or tmode == 0 or (tmode < 0 and d <= c[C_LT]):
        return 0.0, 0.0
    kt, lt = c[C_KT], c[C_LT]
    d3 = d * d * d
    cp, sp = rx / d, rz / d
    # T_x = kt (rx - lt rx / d), T_z = kt (rz - lt rz / d)
    txx = kt * (1.0 - lt * rz * rz / d3)
    txz = kt * lt * rx * rz / d3
    tzz = kt * (1.0 - lt * rx * rx / d3)
    gx[L.X] = txx
    gx[L.X_LOAD] = -txx
    gx[L.Z] = txz
    gx[OFF_C + C_HL] = -txz
    gx[OFF_C + C_KT] = (d - lt) * cp
    gx[OFF_C + C_LT] = -kt * cp
    gz[L.X] = txz
    gz[L.X_LOAD] = -txz
    gz[L.Z] = tzz
    gz[OFF_C + C_HL] = -tzz
    gz[OFF_C + C_KT] = (d - lt) * sp
    gz[OFF_C + C_LT] = -kt * sp
    return kt * (d - lt) * cp, kt * (d - lt) * sp


@njit(cache=True)
def _length_grad(y, c, i, gL):
    """Stance length ``L = h / cos psi`` of leg i and its gradient."""
    s, li = _arm(c, i)
    th = y[L.PITCH]
    psi = y[L.ALPHA[i]] + th
    cp, sp = math.cos(psi), math.sin(psi)
    length = attachment_height(y, c, i) / cp
    gL[:] = 0.0
    gL[L.Z] = 1.0 / cp
    gL[L.PITCH] = s * li * math.cos(th) / cp + length * sp / cp
    gL[L.ALPHA[i]] = length * sp / cp
    gL[I_LB] = -math.sin(th) / cp
    return length


@njit(cache=True)
def foot_height_grad(y, c, i, g):
    """Gradient of the foot height ``h_i - l cos(alpha_i + theta)`` (NZ)."""
    s, li = _arm(c, i)
    th = y[L.PITCH]
    psi = y[L.ALPHA[i]] + th
    g[:] = 0.0
    g[L.Z] = 1.0
    g[L.PITCH] = s * li * math.cos(th) + c[C_L] * math.sin(psi)
    g[L.ALPHA[i]] = c[C_L] * math.sin(psi)
    g[I_LB] = -math.sin(th)
    g[I_L] = -math.cos(psi)


@njit(cache=True)
def liftoff_grad(y, c, i, g):
    """Gradient of the liftoff function ``l - L_i`` (NZ)."""
    _length_grad(y, c, i, g)
    for j in range(NZ):
        g[j] = -g[j]
    g[I_L] += 1.0


@njit(cache=True)
def apex_grad(g):
    """Gradient of the apex function ``dz`` (NZ)."""
    g[:] = 0.0
    g[L.DZ] = 1.0


@njit(cache=True)
def stance_rate_grad(y, c, i, g):
    """Gradient (NZ) of the touchdown reset value ``stance_rate(y, c, i)`` (row ``L.DALPHA[i]`` of dR)."""
    s, li = _arm(c, i)
    th, dth = y[L.PITCH], y[L.DPITCH]
    sth, cth = math.sin(th), math.cos(th)
    psi = y[L.ALPHA[i]] + th
    cp, sp = math.cos(psi), math.sin(psi)
    gL = np.empty(NZ)
    length = _length_grad(y, c, i, gL)
    vhx = y[L.DX] - s * li * dth * sth
    vhz = y[L.DZ] + s * li * dth * cth
    P = vhx * cp + vhz * sp
    dPpsi = -vhx * sp + vhz * cp
    g[:] = 0.0
    # grad P = cp grad vhx + sp grad vhz + dPpsi grad psi
    g[L.DX] = cp
    g[L.DZ] = sp
    g[L.DPITCH] = cp * (-s * li * sth) + sp * (s * li * cth)
    g[L.PITCH] = cp * (-s * li * dth * cth) + sp * (-s * li * dth * sth) + dPpsi
    g[L.ALPHA[i]] = dPpsi
    g[I_LB] = cp * (dth * sth) + sp * (-dth * cth)
    # r = -P / L - dth
    for j in range(NZ):
        g[j] = -(g[j] - P / length * gL[j]) / length
    g[L.DPITCH] -= 1.0


@njit(cache=True)
def rhs_jac(y, c, stance, ksw, J, Jk):
    """Jacobian of :func:`.dynamics.rhs`: ``J`` (NY x NZ) w.r.t. ``(y, c)``, ``Jk`` (NY x 4) w.r.t. ``ksw``."""
    rhs_jac_w(y, c, stance, ksw, J, Jk, np.empty((N_WORK, NZ)), -1)


N_WORK = 11


@njit(cache=True)
def rhs_jac_w(y, c, stance, ksw, J, Jk, w, tmode):
    """:func:`rhs_jac` with a caller's workspace ``w`` (N_WORK x NZ) and tugline mode ``tmode``
    (see :func:`_tension_xz_grad`), for the compiled loops."""
    J[:, :] = 0.0
    Jk[:, :] = 0.0
    th, dth = y[L.PITCH], y[L.DPITCH]
    sth, cth = math.sin(th), math.cos(th)
    gx = w[0]
    gz = w[1]
    tx, tz = _tension_xz_grad(y, c, gx, gz, tmode)
    gfx = w[2]
    gfx[:] = 0.0
    gfz = w[3]
    gfz[:] = 0.0
    gtau = w[4]
    gtau[:] = 0.0
    gL = w[5]
    fx = 0.0
    fz = 0.0
    tau = 0.0
    l = c[C_L]
    for i in range(4):
        if stance[i]:
            s, li = _arm(c, i)
            ia = L.ALPHA[i]
            a = y[ia]
            psi = a + th
            cp, sp = math.cos(psi), math.sin(psi)
            ca, sa = math.cos(a), math.sin(a)
            kk = C_KH if (i == 0 or i == 2) else C_KF
            k = c[kk]
            length = _length_grad(y, c, i, gL)
            f = k * (l - length)
            fx -= f * sp
            fz += f * cp
            tau += s * f * li * ca
            # grad f = (l - L) e_k + k (e_l - grad L); accumulate the sums' gradients
            for j in range(NZ):
                gf = -k * gL[j]
                gfx[j] -= sp * gf
                gfz[j] += cp * gf
                gtau[j] += s * li * ca * gf
            gfk = l - length
            gfx[OFF_C + kk] -= sp * gfk
            gfz[OFF_C + kk] += cp * gfk
            gtau[OFF_C + kk] += s * li * ca * gfk
            gfx[I_L] -= sp * k
            gfz[I_L] += cp * k
            gtau[I_L] += s * li * ca * k
            # the psi dependence of sin/cos psi, and the arm's own terms in the torque
            gfx[L.PITCH] -= f * cp
            gfx[ia] -= f * cp
            gfz[L.PITCH] -= f * sp
            gfz[ia] -= f * sp
            gtau[I_LB] -= f * ca
            gtau[ia] -= s * f * li * sa
    Jm = c[C_J]
    ddth = tau / Jm
    ths = c[C_THS]
    ddx = fx + math.sin(ths) - tx
    ddz = fz - math.cos(ths) - tz
    gddth = w[6]
    gddx = w[7]
    gddz = w[8]
    for j in range(NZ):
        gddth[j] = gtau[j] / Jm
        gddx[j] = gfx[j] - gx[j]
        gddz[j] = gfz[j] - gz[j]
    gddth[OFF_C + C_J] -= tau / (Jm * Jm)
    gddx[OFF_C + C_THS] += math.cos(ths)
    gddz[OFF_C + C_THS] += math.sin(ths)
    gddth[OFF_C + C_CONSISTENT] = 0.0
    # kinematic rows
    J[L.X, L.DX] = 1.0
    J[L.Z, L.DZ] = 1.0
    J[L.PITCH, L.DPITCH] = 1.0
    J[L.X_LOAD, L.DX_LOAD] = 1.0
    for j in range(NZ):
        J[L.DX, j] = gddx[j]
        J[L.DZ, j] = gddz[j]
        J[L.DPITCH, j] = gddth[j]
    ml = c[C_ML]
    for j in range(NZ):
        J[L.DX_LOAD, j] = gx[j] / ml
    J[L.DX_LOAD, OFF_C + C_FRIC] -= 1.0 / ml
    J[L.DX_LOAD, OFF_C + C_ML] -= (tx - c[C_FRIC]) / (ml * ml)
    consistent = c[C_CONSISTENT] != 0.0
    if consistent:
        sfx = fx - tx
        sfz = fz - tz
    else:
        sfx = fx
        sfz = fz
    gp = w[9]
    gq = w[10]
    for i in range(4):
        s, li = _arm(c, i)
        ia = L.ALPHA[i]
        row = L.DALPHA[i]
        a = y[ia]
        da = y[row]
        psi = a + th
        cp, sp = math.cos(psi), math.sin(psi)
        J[ia, row] = 1.0
        if stance[i]:
            vhx = y[L.DX] - s * li * dth * sth
            vhz = y[L.DZ] + s * li * dth * cth
            ahx = ddx + s * li * (-ddth * sth - dth * dth * cth)
            ahz = ddz + s * li * (ddth * cth - dth * dth * sth)
            length = _length_grad(y, c, i, gL)
            dpsi = da + dth
            W = vhx * sp - vhz * cp
            N = -(ahx * cp + ahz * sp) + 2.0 * dpsi * W
            ddpsi = N / length
            # grad N, dense part: -(cp grad ahx + sp grad ahz), grad ahx = gddx - s li sth gddth + ...
            for j in range(NZ):
                gp[j] = -(cp * (gddx[j] - s * li * sth * gddth[j]) + sp * (gddz[j] + s * li * cth * gddth[j]))
            # explicit parts of grad ahx, grad ahz (th, dth, l_b)
            ahx4 = s * li * (-ddth * cth + dth * dth * sth)
            ahx5 = s * li * (-2.0 * dth * cth)
            ahxb = ddth * sth + dth * dth * cth
            ahz4 = s * li * (-ddth * sth - dth * dth * cth)
            ahz5 = s * li * (-2.0 * dth * sth)
            ahzb = -(ddth * cth - dth * dth * sth)
            gp[L.PITCH] -= cp * ahx4 + sp * ahz4
            gp[L.DPITCH] -= cp * ahx5 + sp * ahz5
            gp[I_LB] -= cp * ahxb + sp * ahzb
            # psi dependence of -(ahx cp + ahz sp)
            dpsiA = -(-ahx * sp + ahz * cp)
            gp[L.PITCH] += dpsiA
            gp[ia] += dpsiA
            # 2 W grad dpsi
            gp[row] += 2.0 * W
            gp[L.DPITCH] += 2.0 * W
            # 2 dpsi grad W; grad W = sp grad vhx - cp grad vhz + (vhx cp + vhz sp) grad psi
            t2 = 2.0 * dpsi
            gp[L.DX] += t2 * sp
            gp[L.DZ] += t2 * (-cp)
            gp[L.DPITCH] += t2 * (sp * (-s * li * sth) - cp * (s * li * cth))
            gW4 = sp * (-s * li * dth * cth) - cp * (-s * li * dth * sth) + (vhx * cp + vhz * sp)
            gp[L.PITCH] += t2 * gW4
            gp[ia] += t2 * (vhx * cp + vhz * sp)
            gp[I_LB] += t2 * (sp * (dth * sth) - cp * (-dth * cth))
            for j in range(NZ):
                J[row, j] = (gp[j] - ddpsi * gL[j]) / length - gddth[j]
        else:
            ca, sa = math.cos(a), math.sin(a)
            ks = ksw[i]
            # Q = ddth (1 + s li sa / l) + (sfx cp + sfz sp) / l + ks a / l^2 - s dth^2 li ca / l; row = -Q
            m1 = 1.0 + s * li * sa / l
            for j in range(NZ):
                if consistent:
                    gq[j] = m1 * gddth[j] + (cp * (gfx[j] - gx[j]) + sp * (gfz[j] - gz[j])) / l
                else:
                    gq[j] = m1 * gddth[j] + (cp * gfx[j] + sp * gfz[j]) / l
            gq[ia] += ddth * s * li * ca / l + ks / (l * l) + s * dth * dth * li * sa / l
            gq[I_LB] += -ddth * sa / l + dth * dth * ca / l
            gq[I_L] += (-ddth * s * li * sa / (l * l) - (sfx * cp + sfz * sp) / (l * l) - 2.0 * ks * a / (l * l * l)
                        + s * dth * dth * li * ca / (l * l))
            dpq = (-sfx * sp + sfz * cp) / l
            gq[L.PITCH] += dpq
            gq[ia] += dpq
            gq[L.DPITCH] += -2.0 * s * dth * li * ca / l
            for j in range(NZ):
                J[row, j] = -gq[j]
            Jk[row, i] = -a / (l * l)
    for r in range(NY):
        J[r, OFF_C + C_CONSISTENT] = 0.0
