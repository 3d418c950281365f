"""The stored pulley frames: how far from orthonormal they are, and made orthonormal.

A pulley frame is a (3, 3) array whose rows are its axes ``i, j, k`` in the base frame;
``k`` is the swivel axis. The IRMA configuration stores them orthonormal only to about
1e-3, and a :class:`~cdprlib.robot.Robot` requires 1e-6
(:data:`cdprlib.robot.FRAME_TOLERANCE`): :func:`orthonormal_frame` makes one orthonormal
keeping its swivel axis, the reader's choice (:func:`~cdprlib.io.irma.read_irma_robot`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["orthonormal_frame", "frame_error"]


def orthonormal_frame(frame: np.ndarray) -> np.ndarray:
    """A right-handed orthonormal frame with the swivel axis of ``frame``.

    ``k`` normalised, then ``i = (j x k) / |j x k|``, then ``j = k x i``: the direction of
    ``k`` is kept exactly, ``i`` is made orthogonal to the plane of ``j`` and ``k``, and
    the stored ``i`` is not used (only its handedness shows, in the change).

    Parameters
    ----------
    frame : array_like, shape (3, 3)
        Rows ``i, j, k``, base frame; ``k`` nonzero.

    Returns
    -------
    ndarray, shape (3, 3)
        Rows ``i, j, k``, orthonormal and right-handed (``i x j = k``) to rounding.

    Raises
    ------
    ValueError
        When ``k`` is zero or ``j`` is parallel to it: no such frame.
    """
    frame = np.asarray(frame, dtype=float)
    norms = np.linalg.norm(frame, axis=1)
    if not norms[2] > 0:
        raise ValueError("k is zero: no swivel axis")
    k = frame[2] / norms[2]
    i = np.cross(frame[1], k)
    if not np.linalg.norm(i) > 0:
        raise ValueError("j is parallel to k: no frame keeps k")
    i = i / np.linalg.norm(i)
    return np.array([i, np.cross(k, i), k])


def frame_error(frame: np.ndarray) -> float:
    """The largest departure of ``frame`` from a right-handed orthonormal frame.

    Parameters
    ----------
    frame : array_like, shape (3, 3)
        Rows ``i, j, k``.

    Returns
    -------
    float
        The largest of ``| |v| - 1 |`` over the rows, ``|v . w|`` over the pairs of rows
        and the components of ``|i x j - k|``.
    """
    frame = np.asarray(frame, dtype=float)
    err = [abs(float(np.linalg.norm(v)) - 1.0) for v in frame]
    err += [abs(float(frame[a] @ frame[b])) for a, b in ((0, 1), (0, 2), (1, 2))]
    err.append(float(np.abs(np.cross(frame[0], frame[1]) - frame[2]).max()))
    return max(err)
