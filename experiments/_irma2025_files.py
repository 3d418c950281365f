"""The lab's 2025 IRMA4U runs by name: which files each run is, and the reading of the author's workspaces.

The files come from the public repository fzoffoli/UACDPR_SelfCalibration at commit
:data:`SOURCE_COMMIT`, which has no license: they are read from a folder the user names
(``--data`` or the environment variable ``IRMA4U_DATA``), never copied.

A run is scored against the lab's reference start pose only when the author's workspace
of the run exists: the workspace holds the author's picks (``meas_idx``), the reference
(``zeta_0_real``) and the measurements at the picks. :data:`RUNS` are those runs;
:data:`UNSCORED` names the logs of the repository that have no workspace, with the reason.

The two layouts of a workspace
------------------------------
``ws_selfcalibration_<K>_final.mat`` stores the increments (``delta_length_meas``,
``delta_swivel_meas``, ``delta_yaw_meas``), the absolute ``roll_meas``, ``pitch_meas`` and the
load cells (``loadcell_meas``) at picks 2..K only (K - 1 columns).
``sc_27_medium_a_workspace.mat`` stores them at all K picks: the increments' first column is
the start's own (zero) and the load cells' first column is the start's (``tau_zero``).
:func:`load_workspace` returns them as stored, with the picks they are stored at
(``stored_sets``), after checking that the start's stored increments are zero.

The picks the stored estimate ``X_sol`` was fit to (``fit_sets``) follow from the layout: its
K poses are the start pose and one pose per set. In the final runs the sets are picks 2..K.
In the medium run they are the first K - 1 stored columns, picks 1..K-1: the start pick is a
set of its own (zero increments, its own load cells and inclinometer) and the last pick is
left out. That is how its ``X_sol`` is reproduced (to 1e-3 mm, ``irma2025_author``); with
sets 2..K its poses 2..K are the next pick's, hundreds of mm away.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import pathlib
import warnings

import numpy as np

#: The commit of fzoffoli/UACDPR_SelfCalibration the files come from.
SOURCE_COMMIT = "d6f1681a4f946dff3c00203bf0f95f9950878d4b"
SOURCE_REPOSITORY = "fzoffoli/UACDPR_SelfCalibration"
ROBOT_FILE = "IRMA4U_Mar25.mat"


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the lab's 2025 files and the names of the files that make it.

    Attributes
    ----------
    name : str
        The run's name, the stem of its log (``sc_27_final``).
    K : int
        Its number of configurations (equilibria, the start included).
    log, workspace, targets, parsed : str
        The controller log, the author's workspace (picks, reference, measurements at the
        picks), the targets (struct ``out``: ``opt_meas_config`` 6 x K, ``static_tensions``
        n x K in N) and the author's parsed stream (struct ``st``).
    """

    name: str
    K: int
    log: str
    workspace: str
    targets: str
    parsed: str

    def files(self) -> tuple[str, ...]:
        """The run's file names: log, targets, workspace, parsed stream."""
        return (self.log, self.targets, self.workspace, self.parsed)


def _final(K: int) -> Run:
    return Run(f"sc_{K}_final", K, f"sc_{K}_final.log", f"ws_selfcalibration_{K}_final.mat",
               f"sc_control_target_{K}_final.mat", f"sc_{K}_final_parsed.mat")


#: The runs that can be scored, by name. The medium run's targets are
#: ``sc_control_target_27.mat``: the same numbers as the struct ``out`` of its workspace
#: (checked by ``irma2025_accuracy``), a different grid from the final run's.
RUNS = {r.name: r for r in (
    _final(27), _final(8),
    Run("sc_27_medium_a", 27, "sc_27_medium_a.log", "sc_27_medium_a_workspace.mat", "sc_control_target_27.mat",
        "sc_27_medium_a_parsed.mat"),
)}
#: The logs that cannot be scored, and why: no workspace, so no reference start pose and no picks.
UNSCORED = {
    "sc_8_medium_a": "no workspace: the repository has no reference start pose (zeta_0_real) nor the author's "
                     "picks for this run",
    "sc_8_medium_b": "no workspace (no reference start pose, no picks); its log has no inclinometer lines, and its "
                     "parsed stream sc_8_medium_b_parsed.mat holds the same numbers as sc_8_medium_a_parsed.mat",
}


def run_spec(run) -> Run:
    """The :class:`Run` of a name of :data:`RUNS`, or of a number K (the final K-configuration run).

    Raises
    ------
    ValueError
        For an unknown run, with the reason when it is one of :data:`UNSCORED`.
    """
    if isinstance(run, Run):
        return run
    key = str(run)
    if key.isdigit():
        key = f"sc_{key}_final"
    if key in RUNS:
        return RUNS[key]
    if key in UNSCORED:
        raise ValueError(f"{key}: cannot be scored: {UNSCORED[key]}")
    raise ValueError(f"unknown run {run!r}: one of {', '.join(RUNS)} (or 27, 8 for the final runs)")


def data_folder(folder=None) -> pathlib.Path:
    """The folder of the lab's files: ``folder`` if given, else the environment variable IRMA4U_DATA.

    Raises
    ------
    ValueError
        If neither names an existing folder.
    """
    folder = folder if folder is not None else os.environ.get("IRMA4U_DATA")
    if not folder:
        raise ValueError("no data folder: pass --data FOLDER or set IRMA4U_DATA")
    path = pathlib.Path(folder)
    if not path.is_dir():
        raise ValueError(f"{path}: not a folder")
    return path


def sha256(path) -> str:
    """The sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def workspace_file(run) -> str:
    """The name of the author's workspace of a run (a name of :data:`RUNS` or K for a final run)."""
    return run_spec(run).workspace


def log_file(run) -> str:
    """The name of the controller log of a run (a name of :data:`RUNS` or K for a final run)."""
    return run_spec(run).log


def robot_file(folder) -> pathlib.Path:
    """The lab's robot model in ``folder``: next to the logs, or where the repository keeps it
    (``libs/config/``), so that a checkout of the repository serves as the folder."""
    folder = pathlib.Path(folder)
    here = folder / ROBOT_FILE
    return here if here.is_file() else folder / "libs" / "config" / ROBOT_FILE


def load_robot(folder):
    """The robot model of the lab's MAT file (:func:`cdprlib.io.irma2025.read_irma_mat_robot`)."""
    from cdprlib.io.irma2025 import read_irma_mat_robot

    robot, _ = read_irma_mat_robot(robot_file(folder))
    return robot


_WS_VARIABLES = ["meas_idx", "cable_length_meas", "swivel_meas", "epsilon_meas", "loadcell_meas",
                 "delta_length_meas", "delta_swivel_meas", "roll_meas", "pitch_meas", "delta_yaw_meas", "X_guess",
                 "X_sol", "zeta_0_real", "zita_eq_guess", "sensor_disturb", "self_calib_comp_time",
                 "InitialPositionErrorNorm", "InitialOrientationError", "angle_init_real", "angle_init_sol"]


def _stored_arrays(ws: dict, K: int, name: str) -> dict:
    """The workspace's pick-dependent arrays as stored, the picks they are stored at and the picks
    the stored ``X_sol`` was fit to (0-based; module docstring)."""
    f = lambda v: np.asarray(ws[v], dtype=float)  # noqa: E731
    out = {"delta_length": f("delta_length_meas").T, "delta_swivel": f("delta_swivel_meas").T,
           "roll": f("roll_meas").ravel(), "pitch": f("pitch_meas").ravel(), "delta_yaw": f("delta_yaw_meas").ravel(),
           "loadcells": f("loadcell_meas").T}
    cols = out["delta_length"].shape[0]
    if cols == K - 1:
        return {**out, "layout": "picks 2..K", "stored_sets": np.arange(1, K), "fit_sets": np.arange(1, K)}
    if cols != K:
        raise ValueError(f"{name}: {cols} increment columns, expected {K - 1} or {K}")
    start = max(float(np.abs(out["delta_length"][0]).max()), float(np.abs(out["delta_swivel"][0]).max()),
                abs(float(out["delta_yaw"][0])))
    if start != 0.0:
        raise ValueError(f"{name}: the start's stored increments are not zero ({start:g})")
    return {**out, "layout": "picks 1..K", "stored_sets": np.arange(K), "fit_sets": np.arange(K - 1)}


def load_workspace(folder, run) -> dict:
    """The numbers of the author's workspace of a run that the comparator uses.

    Parameters
    ----------
    folder : path
        The folder of the lab's files.
    run : str or int
        A name of :data:`RUNS`, or K for the final K-configuration run.

    Returns
    -------
    dict
        ``meas_idx`` (K,) int, 1-based picks; ``lengths`` (m), ``swivels`` (rad) (K, 4) at the
        picks; ``incl`` (K, 3) roll, pitch, yaw relative to the homing (rad); as stored, at the
        M picks ``stored_sets`` (0-based; M = K - 1 or K, ``layout`` ``"picks 2..K"`` or
        ``"picks 1..K"``): ``loadcells`` (M, 4) (N), the increments ``delta_length`` (m),
        ``delta_swivel`` (rad) (M, 4), ``roll``, ``pitch``, ``delta_yaw`` (M,) (rad);
        ``fit_sets`` (K - 1,): the picks the stored ``X_sol[1:]`` was fit to (module docstring);
        ``X_guess``, ``X_sol`` (K, 6); ``zeta_0_real``, ``zita_eq_guess`` (6,) (m, rad);
        ``weights`` (the four scales of ``sensor_disturb``: N, m, rad, rad); ``comp_time`` (s)
        and the stored metrics ``InitialPositionErrorNorm`` (m), ``InitialOrientationError``
        (deg), ``angle_init_real``, ``angle_init_sol`` (rad); ``run`` (the name), ``K``.
    """
    import scipy.io

    spec = run_spec(run)
    K = spec.K
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a duplicate variable name (the unreadable fmincon options)
        ws = scipy.io.loadmat(pathlib.Path(folder) / spec.workspace, simplify_cells=True,
                              variable_names=_WS_VARIABLES)
    f = lambda name: np.asarray(ws[name], dtype=float)  # noqa: E731
    sd = ws["sensor_disturb"]
    out = {
        "run": spec.name, "K": K,
        "meas_idx": np.asarray(ws["meas_idx"], dtype=int).ravel(),
        "lengths": f("cable_length_meas").T, "swivels": f("swivel_meas").T, "incl": f("epsilon_meas").T,
        **_stored_arrays(ws, K, spec.workspace),
        "X_guess": f("X_guess").reshape(K, 6), "X_sol": f("X_sol").reshape(K, 6),
        "zeta_0_real": f("zeta_0_real").ravel(), "zita_eq_guess": f("zita_eq_guess").ravel(),
        "weights": {"loadcell": float(sd["loadcell_noise"]), "length": float(sd["length_noise"]),
                    "swivel": float(sd["swivel_noise"]), "incl": float(sd["AHRS_noise"])},
        "comp_time": float(ws["self_calib_comp_time"]),
    }
    for name in ("InitialPositionErrorNorm", "InitialOrientationError", "angle_init_real", "angle_init_sol"):
        out[name] = float(ws[name])
    if out["meas_idx"].shape != (K,) or out["lengths"].shape != (K, 4):
        raise ValueError(f"{spec.workspace}: {out['meas_idx'].size} picks, expected {K}")
    return out
