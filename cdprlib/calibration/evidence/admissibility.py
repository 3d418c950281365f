"""Is the answer physical? Every cable tension of Eq. (12) at p0 and at the solved poses is positive.

A cable that would have to push is not physical, however small the cost: the tensions that
Eq. (12) implies at the start pose and at every solved pose (N, for the robot file's mass)
must all be positive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Admissibility", "admissibility"]


@dataclass(frozen=True)
class Admissibility:
    """What :func:`admissibility` found.

    admissible : bool; min_tension : the smallest tension, N; min_tension_at : ``(k, cable)``,
    1-based cable, k = 0 for p0; note : empty when admissible, else the sentence that says where.
    """

    admissible: bool
    min_tension: float
    min_tension_at: tuple
    note: str = ""


def admissibility(problem, s, p0, st) -> Admissibility:
    """The tensions at p0 (6,) and at the poses of ``st`` (the solution's PoseState), for the
    shared unknowns s of ``problem`` (the robot corrected by the estimated groups)."""
    n = problem.n
    st0 = problem.evaluate(np.asarray(p0, float)[None], s)
    T = np.vstack([st0.T if st0 is not None else np.full((1, n), np.nan), st.T])  # (lam + 1, n)
    k, i = np.unravel_index(int(np.nanargmin(T)), T.shape) if np.isfinite(T).any() else (0, 0)
    min_tension = float(T[k, i])
    admissible = bool(np.isfinite(T).all() and min_tension > 0)
    note = ""
    if not admissible:
        where = "at p0" if k == 0 else f"at the pose of set k = {k}"
        note = (f"not admissible: cable {i + 1} would have to push {where} (tension {min_tension:.3g} N "
                "by Eq. (12)): a slack cable, or the wrong minimum; no answer")
    return Admissibility(admissible=admissible, min_tension=min_tension, min_tension_at=(int(k), int(i) + 1),
                         note=note)
