"""SIMULATED stand-in for the experiments of Sec. 5.2: a virtual prototype with an error budget.

The paper's experiments (Table 2) were run on a physical 3-cable prototype whose start
pose was measured by a VICON motion-capture system. Those data are not public. This
script builds *virtual prototypes* instead: copies of the nominal robot
(``data/robots/cablecon2019.toml``) whose true geometry and sensors differ from the
nominal model by the error budget below, simulates the acquisition of Sec. 4 on the true
(perturbed) robot, and calibrates with the NOMINAL robot, as one would on the real machine.

Error budget (``BUDGET``; every draw seeded, one independent stream per source):

* pulley position: each coordinate of every D_i off by U(-2, 2) mm;
* pulley orientation: every pulley frame turned by a rotation vector whose three
  components (base axes) are U(-1, 1) deg;
* pulley radius: every r_i off by U(-0.5, 0.5) mm (FDM-printed pulleys);
* cable elasticity: a cable of unstretched length l_u under tension T is l_u (1 + T / EA)
  long, EA = 25 kN (a 1 m cable stretches 1 mm per 25 N). The geometry of Eqs. (1)-(8)
  holds for the stretched length; the motor encoder measures the *unstretched* length
  change, so the log gets Delta l* = l_u,k - l_u,0 with l_u = l / (1 + T_act / EA);
* encoder quantization: 16-bit swivel encoders (2 pi / 2^16 rad), 20-bit motor encoders
  on an assumed winch drum of radius 40 mm (2 pi 0.04 / 2^20 m of cable), each with a
  random count phase;
* tension set-point error: the platform settles under T_k + e_k, e_k ~ N(0, 2 N^2) per
  cable and set-point, k = 0 included (``MeasurementModel.tension_std``);
* motion capture: the "measured" start pose is fitted (Kabsch / SVD) to 4 markers on the
  platform whose coordinates each carry U(-0.2, 0.2) mm of error (the VICON figure of
  Sec. 5.2); the fitted orientation therefore carries the matching noise.

Procedure per run: draw a true robot, simulate the acquisition on it (T0 = [40, 40, 40] N,
Tm = [80, 80, 80] N, lam = 60, start equilibrium reached from the nominal p0), apply the
sensor models to the true lengths and swivel angles, calibrate with the nominal robot and
the guess of Eq. (29) from the log's own set-points (nominal T0), and compare p0,opt with
the motion-capture p0 as in Table 2: |e_p| = |P0 - P0,opt| (mm), |e_eps| = |eps0 - eps0,opt|
(deg, the norm of the Tait-Bryan angle difference).

Studies:

* ``runs``: five virtual prototypes, every source on (the format of Table 2);
* ``sources``: each source alone, ``--seeds`` prototypes each (default 50), plus every
  source together (the same draws), an ideal baseline (3 seeds), and the orientation
  error split into its tilt of the swivel axis k_i and its turn about k_i;
* ``orientation_sweep``: the pulley-orientation error alone at the levels
  ``ORIENTATION_LEVELS_DEG``, ``--sweep-seeds`` prototypes each (default 20).

Outputs (``data/results/``): ``virtual_prototype_runs.csv``, ``virtual_prototype_sources.csv``,
``virtual_prototype_orientation_sweep.csv`` and ``virtual_prototype.meta.json`` (input
digest, parameters, budget, timings).

Run: ``.venv/bin/python experiments/virtual_prototype.py [--seeds 50] [--sweep-seeds 20]
[--force]`` (about 80 s of CPU on one core, 2-3 min of wall time on a busy machine; it
returns at once when its inputs are unchanged).
"""

from __future__ import annotations

import os

# One BLAS thread: the machine is shared and the problems are small (see bench_calibration.py).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

import cdprlib  # noqa: E402
from cdprlib.continuation import AcquisitionError, start_equilibrium  # noqa: E402
from cdprlib.noise import MeasurementModel  # noqa: E402
from cdprlib.acquisition import simulate_acquisition  # noqa: E402
from cdprlib.calibration import calibrate, initial_guess  # noqa: E402
from cdprlib.io.logs import MeasurementLog  # noqa: E402
from cdprlib.rotation import angles_from_rotation, rotation_distance, rotation_matrix  # noqa: E402
from cdprlib.studies import atomic_write_text  # noqa: E402

from _provenance import RESULTS, Provenance  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
NAME = "virtual_prototype"
RUNS_CSV = RESULTS / f"{NAME}_runs.csv"
SOURCES_CSV = RESULTS / f"{NAME}_sources.csv"
SWEEP_CSV = RESULTS / f"{NAME}_orientation_sweep.csv"

#: pulley-orientation error levels of the sweep (each rotation-vector component, uniform +-), deg
ORIENTATION_LEVELS_DEG = (0.1, 0.25, 0.5, 1.0, 2.0)

T0 = (40.0, 40.0, 40.0)   # N, Sec. 5.2
TM = (80.0, 80.0, 80.0)   # N, Sec. 5.2
LAM = 60                  # Sec. 5.2

#: The error budget (SI units unless the key says otherwise).
BUDGET = {
    "pulley_position_mm": 2.0,       # each coordinate of D_i, uniform +-
    "pulley_orientation_deg": 1.0,   # each rotation-vector component, uniform +-
    "pulley_radius_mm": 0.5,         # r_i, uniform +-
    "cable_EA_N": 25e3,              # axial stiffness EA (stiffness of a 1 m cable, N/m)
    "swivel_bits": 16,
    "motor_bits": 20,
    "drum_radius_m": 0.040,          # assumed winch drum radius (the paper does not give it)
    "tension_std_N": 2.0,            # Gaussian, per cable and set-point, k = 0 included
    "mocap_mm": 0.2,                 # each marker coordinate, uniform +-
}

#: Motion-capture markers, platform frame (m): four points around P, not coplanar.
MARKERS = np.array([
    [0.15, 0.15, 0.25],
    [-0.15, 0.15, 0.25],
    [-0.15, -0.15, 0.25],
    [0.15, -0.12, 0.32],
])

#: The error sources, in the order of their random streams (changing one never changes another's draws).
SOURCES = ("pulley_position", "pulley_orientation", "pulley_radius", "elasticity", "quantization",
           "tension", "mocap")
SOURCE_LABELS = {
    "pulley_position": "pulley position",
    "pulley_orientation": "pulley orientation",
    "pulley_radius": "pulley radius",
    "elasticity": "cable elasticity",
    "quantization": "encoder quantization",
    "tension": "tension set-point error",
    "mocap": "motion-capture noise",
    "pulley_tilt": "pulley orientation: tilt of k_i only",
    "pulley_spin": "pulley orientation: turn about k_i only",
    "all": "all sources",
    "none": "none (ideal)",
}

FIELDS_POSE = ("x", "y", "z", "phi", "theta", "chi")


# --- the virtual prototype ----------------------------------------------------------------

def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector w (3,), rad (Rodrigues)."""
    a = float(np.linalg.norm(w))
    if a == 0.0:
        return np.eye(3)
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def true_robot(nominal, on: set, rngs: dict, budget=BUDGET):
    """The perturbed ("true") robot: pulley position, orientation and radius errors of ``budget``.

    ``on`` may hold "pulley_tilt" or "pulley_spin" instead of "pulley_orientation": the part
    of each pulley's rotation vector normal to its swivel axis k_i (a tilt of k_i) or
    along it (a turn about k_i, i.e. a shift of the zero of sigma_i), drawn from the same
    stream.
    """
    n = nominal.n
    d = np.array(nominal.d)
    frames = np.array(nominal.frames)
    radius = np.array(nominal.radius)
    # every stream is drawn whether or not its source is on, so that the draws do not depend on `on`
    dd = rngs["pulley_position"].uniform(-1, 1, (n, 3)) * budget["pulley_position_mm"] * 1e-3
    dw = rngs["pulley_orientation"].uniform(-1, 1, (n, 3)) * math.radians(budget["pulley_orientation_deg"])
    dr = rngs["pulley_radius"].uniform(-1, 1, n) * budget["pulley_radius_mm"] * 1e-3
    if "pulley_position" in on:
        d = d + dd
    k = frames[:, 2]
    along = np.einsum("ij,ij->i", dw, k)[:, None] * k
    if "pulley_tilt" in on:
        dw = dw - along
    elif "pulley_spin" in on:
        dw = along
    if on & {"pulley_orientation", "pulley_tilt", "pulley_spin"}:
        # rows of frames[i] are i_i, j_i, k_i in the base frame; each is turned by R_i
        frames = np.stack([frames[i] @ _rotvec_matrix(dw[i]).T for i in range(n)])
    if "pulley_radius" in on:
        radius = radius + dr
    return dataclasses.replace(nominal, name=f"{nominal.name} (virtual prototype)", d=d, frames=frames,
                               radius=radius, source=None)


def quantized_increment(x: np.ndarray, q: float, rng) -> np.ndarray:
    """(K + 1, n) increments x - x[0] as an incremental encoder of resolution q counts them."""
    phase = rng.uniform(0.0, q, size=x.shape[1])
    counts = np.floor((x - x[0] + phase) / q)
    return (counts - counts[0]) * q


def mocap_pose(p: np.ndarray, rng, on: bool) -> np.ndarray:
    """The start pose as the motion-capture system reports it: a rigid fit to 4 noisy markers."""
    R = rotation_matrix(p[3:])
    world = p[:3] + MARKERS @ R.T
    if on:
        world = world + rng.uniform(-1, 1, world.shape) * BUDGET["mocap_mm"] * 1e-3
    # Kabsch: R_hat, t_hat minimizing sum |R_hat m_j + t_hat - y_j|^2
    mc, yc = MARKERS.mean(0), world.mean(0)
    H = (MARKERS - mc).T @ (world - yc)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R_hat = Vt.T @ D @ U.T
    t_hat = yc - R_hat @ mc
    return np.concatenate([t_hat, angles_from_rotation(R_hat)])


def run_once(nominal, p0_nominal, guess, on: set, seed_key, budget=BUDGET) -> dict:
    """One virtual prototype and acquisition with the sources ``on``; the Table 2 errors."""
    ss = np.random.SeedSequence(seed_key)
    children = ss.spawn(len(SOURCES))
    rngs = {s: np.random.default_rng(c) for s, c in zip(SOURCES, children)}
    tension_seed = int(rngs["tension"].integers(2**31))
    rob = true_robot(nominal, on, rngs, budget)
    model = MeasurementModel(tension_std=BUDGET["tension_std_N"] if "tension" in on else 0.0)
    out = {"success": False, "message": ""}
    try:
        acq = simulate_acquisition(rob, np.array(T0), np.array(TM), LAM, model=model, seed=tension_seed,
                                   start_pose=p0_nominal)
    except AcquisitionError as exc:
        out["message"] = f"acquisition: {exc}"
        return out
    # the sensors: motor encoders see the unstretched length, swivel encoders the angle
    l_meas = acq.l
    if "elasticity" in on:
        l_meas = acq.l / (1.0 + acq.T_actual / BUDGET["cable_EA_N"])
    q_model = MeasurementModel(quantize=True, swivel_bits=BUDGET["swivel_bits"], motor_bits=BUDGET["motor_bits"],
                               drum_radius=BUDGET["drum_radius_m"])
    rng_q = rngs["quantization"]
    if "quantization" in on:
        dl = quantized_increment(l_meas, q_model.length_resolution, rng_q)
        ds = quantized_increment(acq.sigma, q_model.swivel_resolution, rng_q)
    else:
        dl, ds = l_meas - l_meas[0], acq.sigma - acq.sigma[0]
    log = MeasurementLog(T=acq.T, dl=dl, dsigma=ds)
    p0_meas = mocap_pose(acq.p0, rngs["mocap"], "mocap" in on)
    t = time.perf_counter()
    res = calibrate(nominal, log, guess=guess)
    out.update({
        "success": bool(res.answered), "message": res.message, "cost": float(res.cost), "nfev": int(res.nfev),
        "time_s": time.perf_counter() - t,
        "dl_stretch_max_mm": float(np.abs((acq.l - acq.l[0]) - (l_meas - l_meas[0])).max() * 1e3),
        "p0_true_shift_mm": float(np.linalg.norm(acq.p0[:3] - p0_nominal[:3]) * 1e3),
    })
    for f, v in zip(FIELDS_POSE, acq.p0):
        out[f"p0_true_{f}"] = v
    for f, v in zip(FIELDS_POSE, p0_meas):
        out[f"p0_meas_{f}"] = v
    if res.answered:
        for f, v in zip(FIELDS_POSE, res.p0):
            out[f"p0_opt_{f}"] = v
        out["e_p_mm"] = float(np.linalg.norm(p0_meas[:3] - res.p0[:3]) * 1e3)
        out["e_eps_deg"] = float(np.degrees(np.linalg.norm(p0_meas[3:] - res.p0[3:])))
        out["e_p_true_mm"] = float(np.linalg.norm(acq.p0[:3] - res.p0[:3]) * 1e3)
        out["e_rot_true_deg"] = float(np.degrees(rotation_distance(acq.p0[3:], res.p0[3:])))
        out["e_l0_max_mm"] = float(np.abs(res.l0 - acq.l0).max() * 1e3)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=50, help="virtual prototypes per error source (default 50)")
    ap.add_argument("--sweep-seeds", type=int, default=20, help="prototypes per orientation level (default 20)")
    ap.add_argument("--runs", type=int, default=5, help="runs with every source on, Table 2 format (default 5)")
    ap.add_argument("--seed", type=int, default=2019, help="base seed (default 2019)")
    ap.add_argument("--force", action="store_true", help="rerun even if the results are up to date")
    args = ap.parse_args(argv)

    prov = Provenance(NAME, script=__file__, data=[ROBOT],
                      params={**vars(args), "budget": BUDGET, "markers": MARKERS.tolist(), "T0": T0, "Tm": TM,
                              "lam": LAM})
    if prov.is_fresh([RUNS_CSV, SOURCES_CSV, SWEEP_CSV]) and not args.force:
        return 0

    t_start = time.perf_counter()
    nominal = cdprlib.load_robot(ROBOT)
    p0_nom = start_equilibrium(nominal, np.array(T0))
    # The guess of Eq. (29) depends only on the nominal robot and the commanded set-points,
    # which are the same in every log: compute it once (calibrate(guess=...)).
    ideal = simulate_acquisition(nominal, np.array(T0), np.array(TM), LAM, start_pose=p0_nom)
    guess = initial_guess(nominal, ideal.to_log(), start_pose=p0_nom)

    everything = set(SOURCES)
    runs = []
    for r in range(args.runs):
        row = {"run": r + 1}
        row.update(run_once(nominal, p0_nom, guess, everything, [args.seed, 0, r]))
        runs.append(row)
        print(f"run {r + 1}: e_p = {row.get('e_p_mm', float('nan')):.1f} mm, "
              f"e_eps = {row.get('e_eps_deg', float('nan')):.2f} deg", flush=True)

    studies = ([(s, {s}, args.seeds) for s in SOURCES]
               + [("all", everything, args.seeds), ("none", set(), 3)]
               + [(s, {s}, args.seeds) for s in ("pulley_tilt", "pulley_spin")])
    rows = []
    for j, (name, on, count) in enumerate(studies):
        t = time.perf_counter()
        for k in range(count):
            row = {"source": name, "label": SOURCE_LABELS[name], "seed": k}
            row.update(run_once(nominal, p0_nom, guess, on, [args.seed, 1, k]))
            rows.append(row)
        ep = [rw.get("e_p_mm", np.nan) for rw in rows if rw["source"] == name]
        print(f"{name:>20}: {count} prototypes, median e_p {np.nanmedian(ep):.2f} mm "
              f"({time.perf_counter() - t:.1f} s)", flush=True)
    # same seed key [seed, 1, k] for every source: "all" uses the very draws of the single-source rows

    # how the error grows with the pulley-orientation error alone (same draws, scaled)
    sweep = []
    t = time.perf_counter()
    for level in ORIENTATION_LEVELS_DEG:
        b = {**BUDGET, "pulley_orientation_deg": level}
        for k in range(args.sweep_seeds):
            row = {"orientation_deg": level, "seed": k}
            row.update(run_once(nominal, p0_nom, guess, {"pulley_orientation"}, [args.seed, 1, k], budget=b))
            sweep.append(row)
    print(f"orientation sweep: {len(sweep)} prototypes ({time.perf_counter() - t:.1f} s)", flush=True)

    def csv_text(df):
        buf = io.StringIO()
        df.to_csv(buf, index=False, float_format="%.10g")
        return buf.getvalue()

    runs_df, src_df, sweep_df = pd.DataFrame(runs), pd.DataFrame(rows), pd.DataFrame(sweep)
    atomic_write_text(RUNS_CSV, csv_text(runs_df))
    atomic_write_text(SOURCES_CSV, csv_text(src_df))
    atomic_write_text(SWEEP_CSV, csv_text(sweep_df))
    elapsed = time.perf_counter() - t_start
    prov.write_meta(extra={
        "budget": BUDGET, "markers_m": MARKERS.tolist(), "T0_N": T0, "Tm_N": TM, "lam": LAM,
        "p0_nominal": p0_nom.tolist(), "elapsed_s": round(elapsed, 1),
        "runs_rows": len(runs_df), "sources_rows": len(src_df), "sweep_rows": len(sweep_df),
        "failures": int(sum((~df["success"]).sum() for df in (runs_df, src_df, sweep_df))),
        "outputs": [str(p.relative_to(ROOT)) for p in (RUNS_CSV, SOURCES_CSV, SWEEP_CSV)],
        "note": "SIMULATED virtual prototype, not the paper's VICON data (not public)",
    })
    print(f"{NAME}: wrote {RUNS_CSV.name}, {SOURCES_CSV.name} in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
