"""The author's formulation of the IRMA4U 2025 self-calibration runs, re-implemented as a comparator.

Run: ``python experiments/irma2025_author.py --data FOLDER [--runs RUN ...] [--bfgs] --out OUT.json``
(or with the folder in the environment variable ``IRMA4U_DATA``; RUN a name of :data:`RUNS`,
``sc_27_final``, ``sc_8_final``, ``sc_27_medium_a``, or 27, 8 for the final runs; default all).
One BLAS thread unless ``--blas-threads`` says otherwise (experiments/_blas.py): with the
default pools the K = 27 solve took 23 s instead of 1.5 s on a loaded 2-core machine. A few
seconds without ``--bfgs``; with it, about a minute (BFGS alone: 46 s for K = 27, 4 s for K = 8).

The lab's 2025 runs of its 4-cable IRMA4U robot (swivel pulleys, load cells, an
inclinometer/AHRS) come with the author's own workspace for three runs, the two final ones
(27 and 8 configurations) and the medium 27-configuration run ``sc_27_medium_a`` (another
grid of targets, another start): the hand-picked equilibria (``meas_idx``, 1-based samples of
the experiment part), the measurements at those picks, the author's estimate of all the poses
(``X_sol``) and the lab's reference start pose (``zeta_0_real``). The run table and the
workspace reader are in ``experiments/_irma2025_files.py``; the other logs of the repository
(``sc_8_medium_a``, ``sc_8_medium_b``) have no workspace, so no reference and no picks, and
are not scored (:data:`UNSCORED`). The files come from the public repository
fzoffoli/UACDPR_SelfCalibration at commit :data:`SOURCE_COMMIT`, which has no license: the
files are read, never copied, and this module is written from a reading of the method, not
from its code.

The author's formulation (what :func:`author_residuals` computes)
-----------------------------------------------------------------
* Unknowns: the K poses ``[x, y, z, phi, theta, psi]`` (R = Rx Ry Rz) of the K picks,
  the start pose first, 6K numbers. No lengths or swivel offsets are unknowns: the start
  pose's lengths and swivel angles are the model's at the start pose.
* Residuals, for the sets k = 2..K only (the picks 2..K in the final runs; in the medium
  run, whose stored ``X_sol`` is reproduced so, the picks 1..K-1: the start pick is a set of
  its own and the last pick is left out, ``fit_sets`` of :func:`load_workspace`):

  - load cells: the model tensions at pose k minus the load cells at pick k. The model
    tensions balance the controlled pose coordinates c = (x, y, z, psi) only,
    ``A_c^T T = (D^T W)_c`` with ``A = dl/dp`` and ``D = blockdiag(I, H)``
    (:func:`pose_coordinate_tensions`); the two free coordinates (phi, theta) are not
    balanced, and no equilibrium constraint or penalty enters the problem;
  - lengths: ``l(p_k) - l(p_1)`` minus the measured length increment;
  - swivel angles: ``sigma(p_k) - sigma(p_1)`` minus the measured increment;
  - inclinometer: ``phi_k - roll_k``, ``theta_k - pitch_k`` (absolute) and
    ``psi_k - psi_1 - (yaw_k - yaw_1)`` (the yaw only by differences).

  The start pick's load cells and inclinometer are not used (in the medium run they are, as
  those of its first set).
* Weights: each residual divided by its kind's scale (``sensor_disturb`` of the workspace:
  10 N, 0.01 m, 1 deg for the swivels, 2 deg for the inclinometer); the cost is half the
  sum of squares.
* Solver: MATLAB's fmincon with no constraints and no bounds, from the nominal
  configurations of the run (``X_guess``), function and step tolerances 1e-10, optimality
  tolerance 1e-8. The gradient the cost function can return is not declared to fmincon in
  the options, so fmincon works from finite differences (its default algorithm: a
  quasi-Newton method). Here the same cost is minimised by :func:`scipy.optimize.least_squares`
  (trust region, tolerances 1e-15); ``--bfgs`` also runs scipy's BFGS on the scalar cost with
  finite-difference gradients, a stand-in for fmincon's way, for its time.

The lab's reference start pose (what :func:`reference_pose` computes)
----------------------------------------------------------------------
A pose from the absolute lengths (the homing pose's model lengths plus the encoder
increments since the homing) and the inclinometer at the start pick, by weighted Gauss-Newton
steps on ``[l(p) - l_meas; phi - roll; theta - pitch; psi - yaw_rel]`` with scales 0.01 m,
1 deg, 1 deg and 3 deg, from 1.05 times the run's nominal start configuration (all six
coordinates scaled). ``stored``: the lab's stopping rule, which stops as soon as every residual
is within 1.05 times its scale (checked before the first step too), or a step is shorter than
1e-4, or after 100 steps. ``converged``: the same cost, stepped until the step is below 1e-14.

Outputs: a JSON with, per run, the reproduction of ``X_sol`` (start pose and all poses),
the solve times against the stored ``self_calib_comp_time``, the reference pose stored and
converged, the orientation metrics (:func:`geodesic_deg` and the author's
:func:`author_angle_error_deg`), the equilibrium residuals of the poses, the consistency of
the stored arrays with the logs at the picks, and the provenance (sha256 of every input file,
the source commit).
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _blas import pin_blas

    pin_blas(sys.argv[1:])

import argparse  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import least_squares, minimize  # noqa: E402

from cdprlib.io.irma2025 import LOGGED_WINCH_RATIOS, read_irma_log_2025  # noqa: E402
from cdprlib.kinematics import dl_dp, inverse_kinematics  # noqa: E402
from cdprlib.rotation import rotation_distance, rotation_matrix  # noqa: E402
from cdprlib.statics import external_wrench, static_residual  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _irma2025_files import (  # noqa: E402,F401  (the run table and the readers, re-exported)
    ROBOT_FILE, RUNS, SOURCE_COMMIT, SOURCE_REPOSITORY, UNSCORED, Run, data_folder, load_robot, load_workspace,
    log_file, robot_file, run_spec, sha256, workspace_file)

#: The controlled pose coordinates x, y, z, psi (the model's DependencyVect).
CONTROLLED = (0, 1, 2, 5)
#: The free pose coordinates phi, theta.
FREE = (3, 4)
#: The scales of the reference pose's residuals: lengths (m), roll and pitch (rad), yaw (rad).
REFERENCE_SCALES = {"length": 0.01, "rollpitch": np.deg2rad(1.0), "yaw": np.deg2rad(3.0)}
#: The reference pose's stopping rule: every residual within (1 + 0.05) of its scale, a step
#: shorter than 1e-4 (norm of the 6 coordinates), at most 100 steps; the first guess is 1.05
#: times the nominal start configuration.
REFERENCE_STOP = {"factor": 1.05, "step": 1e-4, "max_steps": 100, "guess_factor": 1.05}
#: Tolerances of the reproduction of X_sol (start pose): metres and degrees.
REPRODUCTION_TOL = {"mm": 0.05, "deg": 0.01}


def author_measurements(ws: dict, sets=None) -> dict:
    """The author's data from the measurements at the picks: increments relative to pick 1.

    Parameters
    ----------
    ws : dict
        As :func:`load_workspace` returns: ``lengths``, ``swivels`` (K, 4), ``incl`` (K, 3) at
        all K picks; ``loadcells`` (M, 4) at the 0-based picks ``stored_sets`` (M,) (default:
        picks 2..K, M = K - 1).
    sets : array of int, optional
        The 0-based picks that are the sets (K - 1 of them); default ``ws["fit_sets"]``, else
        picks 2..K.

    Returns
    -------
    dict
        ``delta_length`` (m), ``delta_swivel`` (rad) (K - 1, 4); ``incl`` (K - 1, 3) = roll,
        pitch and the yaw increment (rad); ``loadcells`` (K - 1, 4) (N); ``sets`` (K - 1,).
    """
    K = len(ws["lengths"])
    default = np.arange(1, K)
    sets = np.asarray(ws.get("fit_sets", default) if sets is None else sets, dtype=int)
    stored = list(np.asarray(ws.get("stored_sets", default), dtype=int))
    incl = np.array(ws["incl"][sets], dtype=float)
    incl[:, 2] -= ws["incl"][0, 2]
    return {"delta_length": ws["lengths"][sets] - ws["lengths"][0],
            "delta_swivel": ws["swivels"][sets] - ws["swivels"][0],
            "incl": incl, "loadcells": np.asarray(ws["loadcells"], dtype=float)[[stored.index(k) for k in sets]],
            "sets": sets}


def stored_increments_gap(ws: dict) -> float:
    """The largest difference of the workspace's stored increments, roll and pitch from the ones
    recomputed from its measurements at the picks (at the picks ``stored_sets``)."""
    m = author_measurements(ws, sets=ws["stored_sets"])
    stored_incl = np.c_[ws["roll"], ws["pitch"], ws["delta_yaw"]]
    return max(float(np.abs(m["delta_length"] - ws["delta_length"]).max()),
               float(np.abs(m["delta_swivel"] - ws["delta_swivel"]).max()),
               float(np.abs(m["incl"] - stored_incl).max()))


# ------------------------------------------------------------------ statics in pose coordinates

def pose_map(kin) -> np.ndarray:
    """D = blockdiag(I, H), shape (B, 6, 6): the twist of a pose-coordinate rate."""
    D = np.zeros(kin.H.shape[:-2] + (6, 6))
    D[..., :3, :3] = np.eye(3)
    D[..., 3:, 3:] = kin.H
    return D


def generalized_load(robot, kin) -> np.ndarray:
    """``D^T W``, shape (B, 6): the external wrench as generalized forces of the 6 pose coordinates."""
    return np.einsum("...ji,...j->...i", pose_map(kin), external_wrench(robot, kin))


def pose_coordinate_tensions(robot, kin, controlled=CONTROLLED) -> np.ndarray:
    """Tensions balancing the controlled pose coordinates: ``A_c^T T = (D^T W)_c``, shape (B, n), N.

    ``A = dl/dp`` (:func:`cdprlib.kinematics.dl_dp`); with ``controlled`` = (x, y, z, psi)
    these are the lab's model tensions (its static set-points). At a full equilibrium they
    equal :func:`cdprlib.statics.tensions`; elsewhere they differ, since these balance
    pose-coordinate forces, not wrench components.
    """
    c = list(controlled)
    A = dl_dp(kin)[..., c]
    Q = generalized_load(robot, kin)[..., c]
    return np.linalg.solve(np.swapaxes(A, -1, -2), Q[..., None])[..., 0]


def pose_coordinate_unbalance(robot, kin, T=None, controlled=CONTROLLED) -> np.ndarray:
    """``A^T T - D^T W`` on the free pose coordinates, shape (B, 6 - n) (N m per rad).

    With ``T`` None, the tensions of :func:`pose_coordinate_tensions`, so this is the
    unbalanced generalized force on phi and theta: zero exactly at an equilibrium.
    """
    T = pose_coordinate_tensions(robot, kin, controlled) if T is None else np.asarray(T, dtype=float)
    free = [i for i in range(6) if i not in controlled]
    A = dl_dp(kin)
    r = np.einsum("...ni,...n->...i", A, T) - generalized_load(robot, kin)
    return r[..., free]


# ------------------------------------------------------------------ the author's problem

def author_residuals(robot, X, meas: dict, weights: dict) -> np.ndarray:
    """The author's weighted residual vector at the stacked poses X (K, 6) or (6K,).

    Order: load cells (K - 1) x 4, lengths (K - 1) x 4, swivels (K - 1) x 4, inclinometer
    (K - 1) x 3, each divided by its scale in ``weights`` (``loadcell``, ``length``,
    ``swivel``, ``incl``). The cost is half its squared norm.
    """
    P = np.asarray(X, dtype=float).reshape(-1, 6)
    kin = inverse_kinematics(robot, P)
    kin_k = inverse_kinematics(robot, P[1:])
    f_tau = pose_coordinate_tensions(robot, kin_k) - meas["loadcells"]
    f_len = kin.l[1:] - kin.l[0] - meas["delta_length"]
    f_sw = kin.sigma[1:] - kin.sigma[0] - meas["delta_swivel"]
    f_eps = P[1:, 3:] - meas["incl"]
    f_eps[:, 2] -= P[0, 5]
    return np.concatenate([(f_tau / weights["loadcell"]).ravel(), (f_len / weights["length"]).ravel(),
                           (f_sw / weights["swivel"]).ravel(), (f_eps / weights["incl"]).ravel()])


def author_cost(robot, X, meas: dict, weights: dict) -> float:
    """Half the squared norm of :func:`author_residuals`: the author's scalar cost."""
    r = author_residuals(robot, X, meas, weights)
    return 0.5 * float(r @ r)


def solve_author(robot, meas: dict, weights: dict, X0, method: str = "least_squares") -> dict:
    """Minimise the author's cost from the stacked poses ``X0`` (K, 6).

    Parameters
    ----------
    method : {"least_squares", "bfgs"}
        ``least_squares``: :func:`scipy.optimize.least_squares` on the residuals (trust region
        reflective, ``x_scale="jac"``, every tolerance 1e-15, forward-difference Jacobian).
        ``bfgs``: :func:`scipy.optimize.minimize` (BFGS, gtol 1e-6) on the scalar cost with
        finite-difference gradients, as fmincon runs when no gradient is declared.

    Returns
    -------
    dict
        ``X`` (K, 6), ``cost``, ``nfev``, ``time_s``, ``status``, ``message``.
    """
    X0 = np.asarray(X0, dtype=float).reshape(-1, 6)
    t0 = time.perf_counter()
    if method == "least_squares":
        r = least_squares(lambda x: author_residuals(robot, x, meas, weights), X0.ravel(), method="trf",
                          x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        out = {"X": r.x.reshape(-1, 6), "cost": float(r.cost), "nfev": int(r.nfev), "status": int(r.status),
               "message": str(r.message)}
    elif method == "bfgs":
        r = minimize(lambda x: author_cost(robot, x, meas, weights), X0.ravel(), method="BFGS",
                     options={"gtol": 1e-6, "maxiter": 100000})
        out = {"X": r.x.reshape(-1, 6), "cost": float(r.fun), "nfev": int(r.nfev), "status": int(r.status),
               "message": str(r.message)}
    else:
        raise ValueError(f"method must be 'least_squares' or 'bfgs', got {method!r}")
    out["time_s"] = time.perf_counter() - t0
    return out


# ------------------------------------------------------------------ orientation metrics

def geodesic_deg(eps_a, eps_b) -> np.ndarray:
    """The geodesic angle of ``R(eps_a) R(eps_b)^T`` in degrees (R = Rx Ry Rz), shape (...)."""
    return np.degrees(rotation_distance(np.asarray(eps_a, float), np.asarray(eps_b, float)))


def rotation_angle(eps) -> np.ndarray:
    """The rotation angle of R(eps), ``acos((tr R - 1) / 2)`` (rad), shape (...)."""
    R = rotation_matrix(np.asarray(eps, dtype=float))
    return np.arccos(np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0))


def author_angle_error_deg(eps_est, eps_ref) -> np.ndarray:
    """The author's orientation error: ``abs(angle(R_est) - angle(R_ref))`` in degrees.

    The difference of two rotation angles, not a distance between the rotations: two
    different rotations by the same angle score 0.
    """
    return np.degrees(np.abs(rotation_angle(eps_est) - rotation_angle(eps_ref)))


def pose_distance(a, b) -> dict:
    """Position distance (mm) and geodesic orientation distance (deg) of two poses."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return {"distance_mm": float(np.linalg.norm(a[:3] - b[:3]) * 1e3),
            "geodesic_deg": float(geodesic_deg(a[3:], b[3:]))}


# ------------------------------------------------------------------ equilibrium residuals

def equilibrium_residuals(robot, poses) -> dict:
    """How far poses are from static equilibrium under the model (Eq. 13).

    Returns
    -------
    dict
        ``F3`` (B, 2): :func:`cdprlib.statics.static_residual` with the split (f_x, f_y, f_z,
        m_z): the moments m_x, m_y (N m) left over by the tensions that balance the other four
        wrench components; ``F3_norm`` (B,); ``pose_unbalance`` (B, 2): the unbalanced
        generalized forces on phi, theta given the pose-coordinate tensions
        (:func:`pose_coordinate_unbalance`, N m/rad); ``pose_unbalance_norm`` (B,);
        ``tensions`` (B, 4) the pose-coordinate tensions (N).
    """
    kin = inverse_kinematics(robot, np.atleast_2d(np.asarray(poses, dtype=float)))
    F3 = static_residual(robot, kin, split=CONTROLLED)
    U = pose_coordinate_unbalance(robot, kin)
    return {"F3": F3, "F3_norm": np.linalg.norm(F3, axis=-1), "pose_unbalance": U,
            "pose_unbalance_norm": np.linalg.norm(U, axis=-1), "tensions": pose_coordinate_tensions(robot, kin)}


def _equilibrium_summary(robot, poses) -> dict:
    e = equilibrium_residuals(robot, poses)
    return {"F3_norm_Nm": e["F3_norm"].tolist(), "F3_norm_max_Nm": float(e["F3_norm"].max()),
            "pose_unbalance_norm_Nm_per_rad": e["pose_unbalance_norm"].tolist(),
            "pose_unbalance_norm_max": float(e["pose_unbalance_norm"].max())}


# ------------------------------------------------------------------ the reference pose

def reference_residuals(robot, pose, lengths, incl) -> np.ndarray:
    """``[l(p) - lengths; phi - roll; theta - pitch; psi - yaw]``, unweighted (m, rad)."""
    pose = np.asarray(pose, dtype=float)
    return np.concatenate([inverse_kinematics(robot, pose).l - lengths, pose[3:] - incl])


def reference_scales(n: int = 4) -> np.ndarray:
    """The scales of :func:`reference_residuals`: n lengths, roll, pitch, yaw."""
    s = REFERENCE_SCALES
    return np.r_[np.full(n, s["length"]), s["rollpitch"], s["rollpitch"], s["yaw"]]


def reference_pose(robot, lengths, incl, nominal, mode: str = "stored") -> dict:
    """The lab's reference pose from absolute lengths and the inclinometer (weighted Gauss-Newton).

    Parameters
    ----------
    lengths : array (n,)
        Absolute cable lengths (m) at the pick.
    incl : array (3,)
        Roll, pitch and the yaw relative to the homing (rad).
    nominal : array (6,)
        The run's nominal start configuration; the first guess is 1.05 times it.
    mode : {"stored", "converged"}
        ``stored``: the lab's stopping rule (:data:`REFERENCE_STOP`). ``converged``: steps
        until the step's norm is below 1e-14 (at most 200).

    Returns
    -------
    dict
        ``pose`` (6,), ``steps``, ``last_step`` (norm), ``scaled_residuals`` (n + 3,),
        ``cost`` (half the weighted squared norm).
    """
    lengths, incl = np.asarray(lengths, float), np.asarray(incl, float)
    scales = reference_scales(lengths.size)
    W = 1.0 / scales ** 2
    stop = REFERENCE_STOP
    if mode == "stored":
        tol, step_tol, max_steps = stop["factor"] * scales, stop["step"], stop["max_steps"]
    elif mode == "converged":
        tol, step_tol, max_steps = np.zeros_like(scales), 1e-14, 200
    else:
        raise ValueError(f"mode must be 'stored' or 'converged', got {mode!r}")
    x = stop["guess_factor"] * np.asarray(nominal, dtype=float)
    F = reference_residuals(robot, x, lengths, incl)
    dx_norm, k = np.inf, 0
    while np.any(np.abs(F) > tol) and dx_norm >= step_tol and k < max_steps:
        J = np.concatenate([dl_dp(inverse_kinematics(robot, x)), np.c_[np.zeros((3, 3)), np.eye(3)]])
        JW = J.T * W
        dx = -np.linalg.solve(JW @ J, JW @ F)
        x = x + dx
        dx_norm = float(np.linalg.norm(dx))
        k += 1
        F = reference_residuals(robot, x, lengths, incl)
    return {"pose": x, "steps": k, "last_step": dx_norm, "scaled_residuals": F / scales,
            "cost": 0.5 * float(np.sum((F / scales) ** 2))}


def lab_reference(data_folder, run, robot=None, ws=None) -> dict:
    """The lab's reference start pose of a run (a name of :data:`RUNS`, or K for a final run),
    stored and fully converged.

    Returns
    -------
    dict
        ``stored`` and ``converged`` (each as :func:`reference_pose` returns, ``pose`` as a
        list), ``file`` (the workspace's ``zeta_0_real``), ``stored_vs_file_max`` (max
        absolute difference of the stored-rule pose from the file's), ``distance_mm`` and
        ``geodesic_deg`` (stored-rule vs converged).
    """
    folder = pathlib.Path(data_folder)
    robot = load_robot(folder) if robot is None else robot
    ws = load_workspace(folder, run) if ws is None else ws
    out = {}
    for mode in ("stored", "converged"):
        r = reference_pose(robot, ws["lengths"][0], ws["incl"][0], ws["zita_eq_guess"], mode)
        out[mode] = {"pose": r["pose"].tolist(), "steps": r["steps"], "last_step": r["last_step"],
                     "cost": r["cost"], "scaled_residuals": r["scaled_residuals"].tolist()}
    out["file"] = ws["zeta_0_real"].tolist()
    out["stored_vs_file_max"] = float(np.abs(np.asarray(out["stored"]["pose"]) - ws["zeta_0_real"]).max())
    out.update(pose_distance(out["stored"]["pose"], out["converged"]["pose"]))
    return out


# ------------------------------------------------------------------ the author's estimate

def _pose_differences(X, X_ref) -> dict:
    d = np.asarray(X, float) - np.asarray(X_ref, float)
    pos_mm = np.abs(d[:, :3]).max(axis=1) * 1e3
    ang_deg = np.degrees(np.abs(d[:, 3:]).max(axis=1))
    return {"start_mm": float(pos_mm[0]), "start_deg": float(ang_deg[0]),
            "all_mm": float(pos_mm.max()), "all_deg": float(ang_deg.max()),
            "start_distance_mm": float(np.linalg.norm(d[0, :3]) * 1e3),
            "start_geodesic_deg": float(geodesic_deg(X[0, 3:], X_ref[0, 3:]))}


def author_estimate(data_folder, run, robot=None, ws=None, methods=("least_squares",), sets=None) -> dict:
    """The author's formulation solved from the author's picks and stored measurement arrays.

    Parameters
    ----------
    data_folder : path
    run : str or int
        A name of :data:`RUNS` (``sc_27_final``, ``sc_8_final``, ``sc_27_medium_a``), or K (27,
        8) for the final run.
    methods : sequence of str
        Solvers of :func:`solve_author` to run (the first is the one reported as ``X``).
    sets : array of int, optional
        The 0-based picks that are the sets (:func:`author_measurements`); default the ones
        the stored ``X_sol`` was fit to (``fit_sets`` of the workspace).

    Returns
    -------
    dict
        ``run``, ``K``, ``sets`` (the 0-based picks of the sets); ``X`` (K, 6) list: our
        solution (start pose first); ``start_pose``; ``X_sol_file`` (the author's); per method
        ``solves[m]`` with ``cost``, ``nfev``, ``time_s``, ``message`` and ``vs_X_sol`` (max absolute differences: ``start_mm``, ``start_deg``,
        ``all_mm``, ``all_deg`` per coordinate; the start's distance and geodesic angle);
        ``cost_at_X_sol``, ``cost_at_guess``; ``comp_time_file`` (s); ``increments_vs_file``
        (max difference of the increments recomputed from the picks against the stored ones);
        ``reproduced`` (start pose within :data:`REPRODUCTION_TOL`).
    """
    folder = pathlib.Path(data_folder)
    robot = load_robot(folder) if robot is None else robot
    ws = load_workspace(folder, run) if ws is None else ws
    meas = author_measurements(ws, sets=sets)
    inc_diff = stored_increments_gap(ws)
    w = ws["weights"]
    solves = {}
    for m in methods:
        s = solve_author(robot, meas, w, ws["X_guess"], method=m)
        s["vs_X_sol"] = _pose_differences(s["X"], ws["X_sol"])
        solves[m] = s
    main_solve = solves[methods[0]]
    X = main_solve["X"]
    dif = main_solve["vs_X_sol"]
    return {
        "run": ws["run"], "K": ws["K"], "sets": meas["sets"].tolist(), "X": X.tolist(), "start_pose": X[0].tolist(),
        "X_sol_file": ws["X_sol"].tolist(),
        "solves": {m: {k: v for k, v in s.items() if k != "X"} for m, s in solves.items()},
        "cost_at_X_sol": author_cost(robot, ws["X_sol"], meas, w), "cost_at_guess": author_cost(robot, ws["X_guess"],
                                                                                                  meas, w),
        "comp_time_file_s": ws["comp_time"], "increments_vs_file": inc_diff, "weights": w,
        "reproduced": bool(dif["start_mm"] <= REPRODUCTION_TOL["mm"] and dif["start_deg"] <= REPRODUCTION_TOL["deg"]),
        "residual_rms": _residual_rms(robot, X, meas),
    }


def _residual_rms(robot, X, meas) -> dict:
    """RMS of each residual kind at X (N, mm, deg, deg), unweighted."""
    unit = {"loadcell": 1.0, "length": 1.0, "swivel": 1.0, "incl": 1.0}
    r = author_residuals(robot, X, meas, unit)
    n = meas["loadcells"].size
    m = meas["incl"].size
    parts = {"loadcell_N": r[:n], "length_mm": r[n:2 * n] * 1e3, "swivel_deg": np.degrees(r[2 * n:3 * n]),
             "incl_deg": np.degrees(r[3 * n:3 * n + m])}
    return {k: float(np.sqrt(np.mean(v ** 2))) for k, v in parts.items()}


def picks_check(data_folder, run, robot=None, ws=None) -> dict:
    """The stored arrays at the picks against the controller log read by cdprlib (max abs differences).

    The log is read with the controller's logged winch ratios (the author's processing); the
    picks are 1-based samples of the experiment part; the load cells are compared at the picks
    the workspace stores them for (``stored_sets``).
    """
    folder = pathlib.Path(data_folder)
    robot = load_robot(folder) if robot is None else robot
    ws = load_workspace(folder, run) if ws is None else ws
    e, _, _ = read_irma_log_2025(folder / log_file(ws["run"]), robot, logged_ratios=LOGGED_WINCH_RATIOS)
    i = ws["meas_idx"] - 1
    lc = float(np.abs(e.tau[i[ws["stored_sets"]]] - ws["loadcells"]).max())
    return {"length_m": float(np.abs(e.length[i] - ws["lengths"]).max()),
            "swivel_rad": float(np.abs(e.swivel[i] - ws["swivels"]).max()),
            "incl_rad": float(np.abs(e.incl[i] - ws["incl"]).max()),
            "loadcell_N": lc}


def run_summary(data_folder, run, methods=("least_squares",), robot=None) -> dict:
    """Everything this module reports for a run (a name of :data:`RUNS`, or K for a final run;
    see the module docstring)."""
    folder = pathlib.Path(data_folder)
    robot = load_robot(folder) if robot is None else robot
    ws = load_workspace(folder, run)
    est = author_estimate(folder, run, robot=robot, ws=ws, methods=methods)
    ref = lab_reference(folder, run, robot=robot, ws=ws)
    X = np.asarray(est["X"])
    start_file = ws["X_sol"][0]
    orient = {}
    for name, p in (("ours", X[0]), ("X_sol_file", start_file)):
        orient[name] = {}
        for rname in ("stored", "converged"):
            q = np.asarray(ref[rname]["pose"])
            orient[name][f"vs_reference_{rname}"] = {
                "position_mm": float(np.linalg.norm(p[:3] - q[:3]) * 1e3),
                "geodesic_deg": float(geodesic_deg(p[3:], q[3:])),
                "author_metric_deg": float(author_angle_error_deg(p[3:], q[3:]))}
    orient["file_metrics"] = {"InitialPositionErrorNorm_mm": ws["InitialPositionErrorNorm"] * 1e3,
                              "InitialOrientationError_deg": ws["InitialOrientationError"],
                              "angle_init_real_deg": float(np.degrees(ws["angle_init_real"])),
                              "angle_init_sol_deg": float(np.degrees(ws["angle_init_sol"]))}
    equil = {"X_sol_file": _equilibrium_summary(robot, ws["X_sol"]),
             "ours": _equilibrium_summary(robot, X),
             "reference_stored": _equilibrium_summary(robot, ref["stored"]["pose"]),
             "reference_converged": _equilibrium_summary(robot, ref["converged"]["pose"])}
    return {"author_estimate": est, "lab_reference": ref, "orientation": orient, "equilibrium": equil,
            "picks_vs_log": picks_check(folder, run, robot=robot, ws=ws), "workspace_layout": ws["layout"]}


def input_files(runs) -> list[str]:
    """The names of the input files read for the runs (names of :data:`RUNS`, or K for a final run)."""
    return [ROBOT_FILE] + [f for r in runs for f in (workspace_file(r), log_file(r))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="folder of the lab's files (else the environment variable IRMA4U_DATA)")
    ap.add_argument("--runs", nargs="+", default=list(RUNS), metavar="RUN",
                    help=f"runs by name ({', '.join(RUNS)}) or 27, 8 for the final runs (default: all)")
    ap.add_argument("--bfgs", action="store_true",
                    help="also minimise with BFGS and finite-difference gradients (fmincon's way; slow for K=27)")
    ap.add_argument("--out", required=True, help="the JSON to write")
    ap.add_argument("--blas-threads", default="1",
                    help="BLAS threads ('default' leaves the environment alone; the timings need 1 on 2 shared cores)")
    args = ap.parse_args(argv)
    try:
        folder = data_folder(args.data)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        names = [run_spec(r).name for r in args.runs]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    methods = ("least_squares", "bfgs") if args.bfgs else ("least_squares",)
    robot = load_robot(folder)
    runs = {}
    for name in names:
        runs[name] = run_summary(folder, name, methods=methods, robot=robot)
        est = runs[name]["author_estimate"]["solves"]["least_squares"]
        print(f"{name}: start pose vs X_sol {est['vs_X_sol']['start_mm']:.2e} mm, "
              f"{est['vs_X_sol']['start_deg']:.2e} deg; all poses {est['vs_X_sol']['all_mm']:.2e} mm, "
              f"{est['vs_X_sol']['all_deg']:.2e} deg; {est['time_s']:.2f} s")
    out = {"source": {"repository": SOURCE_REPOSITORY, "commit": SOURCE_COMMIT},
           "inputs": {name: sha256(robot_file(folder) if name == ROBOT_FILE else folder / name)
                      for name in input_files(names)},
           "tolerances": REPRODUCTION_TOL, "python": platform.python_version(),
           "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
           "runs": runs}
    text = json.dumps(out, indent=1, allow_nan=False, default=_json_default) + "\n"
    pathlib.Path(args.out).write_text(text, encoding="utf-8")
    return 0


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")


if __name__ == "__main__":
    sys.exit(main())
