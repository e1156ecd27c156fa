"""Rotation kernels on plain float64 arrays (Numba).

Conventions used throughout the solver
--------------------------------------
A triad is stored as a 3x3 array ``D`` whose *rows* are the unit vectors
``D[0] = D^1``, ``D[1] = D^2``, ``D[2] = D^3`` (Cartesian components).  A
rotation matrix ``R`` acts on a vector ``v`` as ``R @ v``; rotating a triad
rotates each of its rows.
"""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def rodrigues(wx, wy, wz, R):
    """Fill ``R`` with the rotation by angle |w| about w (Rodrigues' formula).

    ``w`` is a rotation vector (rad). Uses the series for small angles so that
    the result is exactly orthogonal to round-off for every |w|.
    """
    th2 = wx * wx + wy * wy + wz * wz
    if th2 < 1e-16:
        # sin(t)/t and (1-cos t)/t^2 by their Taylor series (error O(t^4)).
        s = 1.0 - th2 / 6.0
        c = 0.5 - th2 / 24.0
    else:
        th = np.sqrt(th2)
        s = np.sin(th) / th
        c = (1.0 - np.cos(th)) / th2
    R[0, 0] = 1.0 - c * (wy * wy + wz * wz)
    R[0, 1] = -s * wz + c * wx * wy
    R[0, 2] = s * wy + c * wx * wz
    R[1, 0] = s * wz + c * wx * wy
    R[1, 1] = 1.0 - c * (wx * wx + wz * wz)
    R[1, 2] = -s * wx + c * wy * wz
    R[2, 0] = -s * wy + c * wx * wz
    R[2, 1] = s * wx + c * wy * wz
    R[2, 2] = 1.0 - c * (wx * wx + wy * wy)


@njit(cache=True, error_model="numpy")
def rotate_triad(D, R, out):
    """out[i] = R @ D[i] for the three rows of the triad D (out may alias D)."""
    for i in range(3):
        x = D[i, 0]
        y = D[i, 1]
        z = D[i, 2]
        out[i, 0] = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z
        out[i, 1] = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z
        out[i, 2] = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z


@njit(cache=True, error_model="numpy")
def relative_quaternion(Da, Db, q):
    """Unit quaternion q = (w, x, y, z), w >= 0, of the rotation A with Db[i] = A Da[i].

    A = sum_i Db[i] Da[i]^T. Shepperd's method keeps full precision at every
    angle; the sign is chosen so that the rotation angle lies in [0, pi].
    """
    a00 = 0.0
    a01 = 0.0
    a02 = 0.0
    a10 = 0.0
    a11 = 0.0
    a12 = 0.0
    a20 = 0.0
    a21 = 0.0
    a22 = 0.0
    for i in range(3):
        a00 += Db[i, 0] * Da[i, 0]
        a01 += Db[i, 0] * Da[i, 1]
        a02 += Db[i, 0] * Da[i, 2]
        a10 += Db[i, 1] * Da[i, 0]
        a11 += Db[i, 1] * Da[i, 1]
        a12 += Db[i, 1] * Da[i, 2]
        a20 += Db[i, 2] * Da[i, 0]
        a21 += Db[i, 2] * Da[i, 1]
        a22 += Db[i, 2] * Da[i, 2]
    tr = a00 + a11 + a22
    if tr >= a00 and tr >= a11 and tr >= a22:
        w = 0.5 * np.sqrt(max(1.0 + tr, 0.0))
        f = 0.25 / w
        x = (a21 - a12) * f
        y = (a02 - a20) * f
        z = (a10 - a01) * f
    elif a00 >= a11 and a00 >= a22:
        x = 0.5 * np.sqrt(max(1.0 + 2.0 * a00 - tr, 0.0))
        f = 0.25 / x
        w = (a21 - a12) * f
        y = (a01 + a10) * f
        z = (a02 + a20) * f
    elif a11 >= a22:
        y = 0.5 * np.sqrt(max(1.0 + 2.0 * a11 - tr, 0.0))
        f = 0.25 / y
        w = (a02 - a20) * f
        x = (a01 + a10) * f
        z = (a12 + a21) * f
    else:
        z = 0.5 * np.sqrt(max(1.0 + 2.0 * a22 - tr, 0.0))
        f = 0.25 / z
        w = (a10 - a01) * f
        x = (a02 + a20) * f
        y = (a12 + a21) * f
    if w < 0.0:
        w = -w
        x = -x
        y = -y
        z = -z
    nrm = np.sqrt(w * w + x * x + y * y + z * z)
    q[0] = w / nrm
    q[1] = x / nrm
    q[2] = y / nrm
    q[3] = z / nrm


@njit(cache=True, error_model="numpy")
def quaternion_matrix(q, R):
    """Rotation matrix of the unit quaternion q = (w, x, y, z)."""
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, error_model="numpy")
def half_quaternion(q, qh):
    """Square root of a unit quaternion with w >= 0: the same axis, half the angle."""
    w = 1.0 + q[0]
    nrm = np.sqrt(w * w + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    qh[0] = w / nrm
    qh[1] = q[1] / nrm
    qh[2] = q[2] / nrm
    qh[3] = q[3] / nrm


def rot_z(theta):
    """Rotation matrix about +z by theta (rad), NumPy helper for set-up code."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(theta):
    """Rotation matrix about +y by theta (rad): takes +z towards +x; for an array of angles,
    one matrix per angle (shape theta.shape + (3, 3))."""
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros(np.shape(theta) + (3, 3))
    R[..., 0, 0] = R[..., 2, 2] = c
    R[..., 0, 2] = s
    R[..., 2, 0] = -s
    R[..., 1, 1] = 1.0
    return R
