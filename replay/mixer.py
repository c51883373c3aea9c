"""Mixers: total thrust and body torques to rotor-speed commands, for every frame of
:data:`flightlog.replay.vehicle.FRAME_LAYOUTS` (quad X / + / H, hexa X / +, octa X / +, octaquad X / +).

The allocation matrix (``flightlog.replay.plant.allocation_matrix``, the pseudo-inverse of the frame's
effectiveness matrix) gives each motor's thrust. Saturation keeps priorities in the order
ArduPilot uses: roll/pitch first (scaled down together only if even they do not fit), then
the collective thrust (moved only as far as roll/pitch need to fit between the motor
limits), then yaw (scaled down to the headroom left).
"""

from __future__ import annotations

import math

import numpy as np

from flightlog.jit import njit

from flightlog.replay.plant import P_ALLOC, P_KT, P_NMOT, P_WMAX, P_WMIN
from flightlog.replay.vehicle import MAX_MOTORS

@njit(cache=True)
def mix(thrust_n, tau_x_nm, tau_y_nm, tau_z_nm, p, wcmd, work):
    """Rotor speed commands (rad/s) into ``wcmd`` for the demanded thrust (N) and torques (N m).

    ``work`` is scratch of length >= 2 * MAX_MOTORS. Returns a flag: 0 nothing limited,
    1 collective thrust limited, 2 yaw limited, 3 roll/pitch limited (the highest applies).
    """
    n = int(p[P_NMOT])
    kt = p[P_KT]
    f_min = kt * p[P_WMIN] * p[P_WMIN]
    f_max = kt * p[P_WMAX] * p[P_WMAX]
    span = f_max - f_min
    rp = work[:MAX_MOTORS]
    yaw = work[MAX_MOTORS:2 * MAX_MOTORS]
    flag = 0
    rp_lo = 1e300
    rp_hi = -1e300
    for i in range(n):
        rp[i] = p[P_ALLOC + 4 * i + 1] * tau_x_nm + p[P_ALLOC + 4 * i + 2] * tau_y_nm
        yaw[i] = p[P_ALLOC + 4 * i + 3] * tau_z_nm
        if rp[i] < rp_lo:
            rp_lo = rp[i]
        if rp[i] > rp_hi:
            rp_hi = rp[i]
    # 1. roll/pitch: scaled down together only if even they do not fit
    if rp_hi - rp_lo > span:
        k = span / (rp_hi - rp_lo)
        for i in range(n):
            rp[i] *= k
        rp_lo *= k
        rp_hi *= k
        flag = 3
    # 2. collective: moved only as far as roll/pitch need
    collective = thrust_n / n
    low = f_min - rp_lo
    high = f_max - rp_hi
    if collective < low:
        collective = low
        if flag == 0:
            flag = 1
    elif collective > high:
        collective = high
        if flag == 0:
            flag = 1
    # 3. yaw: the largest share that fits in the headroom left
    scale = 1.0
    for i in range(n):
        base = collective + rp[i]
        if yaw[i] > 0.0:
            room = (f_max - base) / yaw[i]
        elif yaw[i] < 0.0:
            room = (f_min - base) / yaw[i]
        else:
            continue
        if room < scale:
            scale = room
    if scale < 0.0:
        scale = 0.0
    if scale < 1.0 and flag < 2:
        flag = 2
    for i in range(MAX_MOTORS):
        if i < n:
            f = collective + rp[i] + scale * yaw[i]
            if f < f_min:
                f = f_min
            if f > f_max:
                f = f_max
            wcmd[i] = math.sqrt(f / kt)
        else:
            wcmd[i] = 0.0
    return flag


def mix_py(thrust_n: float, torque_nm, packed: np.ndarray) -> tuple[np.ndarray, int]:
    """Python-side helper: (rotor speed commands in rad/s for the frame's motors, limit flag)."""
    wcmd = np.zeros(MAX_MOTORS)
    work = np.zeros(2 * MAX_MOTORS)
    flag = mix(float(thrust_n), float(torque_nm[0]), float(torque_nm[1]), float(torque_nm[2]), packed, wcmd, work)
    return wcmd[:int(packed[P_NMOT])].copy(), int(flag)
