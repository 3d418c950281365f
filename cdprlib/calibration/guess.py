r"""The initial guess of the calibration, Eq. (29).

The equilibria p_k,comp for the tension set-points T_k, found by continuation from the
start equilibrium (the unique stable solution of Eq. 9 for T_0,
:func:`cdprlib.continuation.start_equilibrium`), with sigma^0 and l^0 taken at p_0,comp. By
default the set-points are the log's own. With an assumed start tension ``guess_T0`` the
set-points are rebuilt by the schedule of Sec. 4 from ``guess_T0`` to the log's largest
set-point of each actuator, which is how Sec. 5.1 builds its perturbed guess
(T0,pert = [46.6, 23.9, 32.6] N: the printed 46.9 is taken as a typo, see the equilibria
chapter of the book).

References: [IMC19]_, Secs. 4 and 5.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..acquisition import tension_schedule
from ..continuation import AcquisitionError, follow_equilibria, start_equilibrium
from ..kinematics import inverse_kinematics
from ..io.logs import UNSTATED, MeasurementLog
from .layout import pack_unknowns
from .problem import check_log

__all__ = ["CalibrationGuess", "initial_guess"]


@dataclass(frozen=True)
class CalibrationGuess:
    """An initial guess X_guess of Eq. (21): Eq. (29), or one that needs no tension (``source``).

    Attributes
    ----------
    T : (lam + 1, n) set-points the guess was computed for, N (row 0: the start tension); for a
        tension-free guess the log's T columns as they are (not used).
    poses : (lam + 1, 6) equilibria p_k,comp (row 0 is p_0,comp); for a tension-free guess the
        poses of the search's solution, row 0 its start pose by Eq. (15).
    sigma0, l0 : (n,) swivel angles (rad, in (-pi, pi]) and cable lengths (m) at p_0,comp.
    margin : (lam + 1,) stability margins of the guess equilibria (NaN for a guess that
        computes no equilibrium).
    source : how it was made: ``"eq29"`` (:func:`initial_guess`), ``"pose"`` (from a start
        pose, no tension: :func:`cdprlib.calibration.search.pose_guess`) or ``"search"``
        (:func:`cdprlib.calibration.search.search_guess`).
    """

    T: np.ndarray
    poses: np.ndarray
    sigma0: np.ndarray
    l0: np.ndarray
    margin: np.ndarray
    source: str = "eq29"

    @property
    def p0(self) -> np.ndarray:
        """(6,) p_0,comp."""
        return self.poses[0]

    @property
    def x(self) -> np.ndarray:
        """(2n + 6 lam,) X_guess = [sigma0_comp; l0_comp; p_1,comp; ...; p_lam,comp] (Eq. 29)."""
        return pack_unknowns(self.sigma0, self.l0, self.poses[1:])


def initial_guess(robot, log: MeasurementLog, guess_T0=None, start_pose=None, starts: int = 400,
                  seed: int = 0, progress: bool = False) -> CalibrationGuess:
    """The initial guess of Eq. (29) for ``log``.

    Parameters
    ----------
    robot : Robot
    log : MeasurementLog
    guess_T0 : (n,) optional assumed start tension, N. Without it the set-points are the
        log's own; with it they are rebuilt by :func:`cdprlib.acquisition.tension_schedule`
        from ``guess_T0`` up to ``log.Tm`` with the log's lam (which must then be a multiple
        of 2n), as in Sec. 5.1.
    start_pose : (6,) optional; picks the start equilibrium when the start tension has
        several stable ones.
    starts, seed : the multi-start for the start equilibrium (run once per process for the
        same robot and start tension: :func:`cdprlib.continuation.start_equilibrium` keeps
        the pose it found).
    progress : a progress bar of the continuation over the set-points on stderr; off by default.

    Raises
    ------
    ValueError; AcquisitionError naming k when no unique stable start exists or the
    continuation loses an equilibrium or meets an unstable one.
    """
    check_log(robot, log)
    if log.tension_unit == UNSTATED:
        raise ValueError(
            f"{log.source or 'the log'}: it does not state the unit of its T columns: the guess of Eq. (29) needs "
            "cable tensions in N, and a controller's torques read as newtons give a wrong minimum. If they are "
            "tensions in newtons, add the line '# tension_unit: N' before the header line; otherwise calibrate "
            "it from a search (guess='search', cdpr calibrate --guess search), which uses no tension, or from "
            "an explicit start pose")
    if not log.in_newtons:
        raise ValueError(
            f"{log.source or 'the log'}: its T columns are in {log.tension_unit!r}, not newtons: the guess of "
            "Eq. (29) needs cable tensions in N. Calibrate it from a search (guess='search', "
            "cdpr calibrate --guess search), which uses no tension, or from an explicit start pose")
    if guess_T0 is None:
        T = np.array(log.T)
    else:
        try:
            T = tension_schedule(guess_T0, log.Tm, log.lam)
        except ValueError as exc:
            raise ValueError(f"initial guess (Eq. 29) from guess_T0: {exc}") from None
        if T.shape[1] != robot.n:
            raise ValueError(f"guess_T0 has {T.shape[1]} values, the robot has {robot.n} cables")
    try:
        p0 = start_equilibrium(robot, T[0], start_pose=start_pose, starts=starts, seed=seed)
        poses, margin = follow_equilibria(robot, T, p0, what="guess set-point", progress=progress)
    except AcquisitionError as exc:
        raise AcquisitionError(f"initial guess (Eq. 29): {exc}", k=exc.k) from None
    kin = inverse_kinematics(robot, poses[0])
    return CalibrationGuess(T=T, poses=poses, sigma0=kin.sigma.copy(), l0=kin.l.copy(), margin=margin)
