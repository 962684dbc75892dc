"""Pose similarity of the paper's eq. 1, vectorised over many pose pairs.

For two poses ``a`` and ``b`` of one region (``Lr`` landmarks each, with a velocity per
landmark), eq. 1 sums over the landmarks::

    s(a, b) = sum_l  d_l + lam * v_l * d_l
    d_l     = |a_l - b_l|                       (Euclidean distance, pixels)
    v_l     = 1 - |dot(u(va_l), u(vb_l))|       (velocity influence, in [0, 1])

with ``u`` the unit vector. ``v_l`` is 0 for parallel or opposite motion and 1 for
perpendicular motion, so poses moving along different directions count as further
apart. Lower ``s`` means more similar; ``s(a, a) = 0``.

Zero velocity: a landmark whose speed is below ``VEL_EPS`` (px/frame) in either pose
has no defined direction, so its influence is ``v_l = 0`` and only the distance counts
(at rest the pose is judged by where it is, not by an arbitrary direction). The
function is continuous in the distance but steps at ``VEL_EPS`` in the influence.

Everything works on stacks through broadcasting: one pose against every node
(``a (Lr, 2)``, ``b (N, Lr, 2)`` -> ``(N,)``) or all pairs of two sets
(``a (M, 1, Lr, 2)``, ``b (1, N, Lr, 2)`` -> ``(M, N)``). ``prepare_velocity`` turns
velocities into (unit vectors, moving mask) once, so repeated comparisons against the
same nodes skip the normalisation.
"""

from __future__ import annotations

import numpy as np

#: Speed (px/frame) below which a landmark counts as not moving (no direction).
VEL_EPS = 1e-3
#: Default weight of the velocity influence in eq. 1.
DEFAULT_LAMBDA = 0.5


def prepare_velocity(vel: np.ndarray, eps: float = VEL_EPS) -> np.ndarray:
    """Unit velocities with non-moving landmarks set to zero.

    Parameters
    ----------
    vel : ndarray, shape (..., Lr, 2)
        Landmark velocities, px/frame.
    eps : float
        Speeds below this count as zero velocity.

    Returns
    -------
    ndarray, shape (..., Lr, 3)
        ``[..., :2]`` the unit velocity (zeros where not moving), ``[..., 2]`` 1.0 where
        the landmark moves and 0.0 where it does not. The same dtype as ``vel`` (float
        inputs) or float64.
    """
    vel = np.asarray(vel)
    if not np.issubdtype(vel.dtype, np.floating):
        vel = vel.astype(np.float64)
    if vel.shape[-1:] != (2,):
        raise ValueError(f"expected velocities of shape (..., Lr, 2), got {vel.shape}")
    speed = np.sqrt(np.einsum("...i,...i->...", vel, vel))
    moving = speed >= eps
    out = np.zeros((*vel.shape[:-1], 3), dtype=vel.dtype)
    np.divide(vel, speed[..., None], out=out[..., :2], where=moving[..., None])
    out[..., 2] = moving
    return out


def similarity_prepared(
    pose_a: np.ndarray,
    uvel_a: np.ndarray,
    pose_b: np.ndarray,
    uvel_b: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
) -> np.ndarray:
    """Eq. 1 between broadcastable stacks of poses with prepared velocities.

    Parameters
    ----------
    pose_a, pose_b : ndarray, shape (..., Lr, 2)
        Poses (absolute or displacements from one common neutral: only differences
        matter), broadcastable against each other.
    uvel_a, uvel_b : ndarray, shape (..., Lr, 3)
        ``prepare_velocity`` of the poses' velocities, broadcastable like the poses.
    lam : float
        Weight of the velocity influence (>= 0).

    Returns
    -------
    ndarray, shape (...)
        Similarity (>= 0; 0 for identical poses), summed over the ``Lr`` landmarks.
    """
    diff = pose_a - pose_b
    dist = np.sqrt(np.einsum("...i,...i->...", diff, diff))
    # moving_a * moving_b - |cos|: 1 - |cos| when both move, 0 otherwise (|cos| is 0
    # there too, because a non-moving landmark's unit vector is zero).
    cos = np.einsum("...i,...i->...", uvel_a[..., :2], uvel_b[..., :2])
    infl = uvel_a[..., 2] * uvel_b[..., 2] - np.abs(cos)
    return np.einsum("...l,...l->...", dist, 1.0 + lam * infl)


def similarity(
    pose_a: np.ndarray,
    vel_a: np.ndarray,
    pose_b: np.ndarray,
    vel_b: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
    eps: float = VEL_EPS,
) -> np.ndarray:
    """Eq. 1 between broadcastable stacks of poses and their raw velocities.

    Parameters
    ----------
    pose_a, pose_b : ndarray, shape (..., Lr, 2)
        Poses, broadcastable against each other.
    vel_a, vel_b : ndarray, shape (..., Lr, 2)
        Landmark velocities (px/frame) of the poses, broadcastable like the poses.
    lam : float
        Weight of the velocity influence (>= 0).
    eps : float
        Speed below which a landmark has no direction (influence 0, see module doc).

    Returns
    -------
    ndarray, shape (...)
        Similarity, summed over the landmarks.

    Notes
    -----
    One pose against every node: ``similarity(p, v, nodes, node_vel)`` -> ``(N,)``; all
    pairs: ``similarity(A[:, None], VA[:, None], B[None], VB[None])`` -> ``(M, N)``.
    """
    pose_a = np.asarray(pose_a)
    pose_b = np.asarray(pose_b)
    if pose_a.shape[-1:] != (2,) or pose_b.shape[-1:] != (2,):
        raise ValueError(
            f"expected poses of shape (..., Lr, 2), got {pose_a.shape} and {pose_b.shape}"
        )
    return similarity_prepared(
        pose_a, prepare_velocity(vel_a, eps), pose_b, prepare_velocity(vel_b, eps), lam
    )
