"""The swivel-angle discrepancy of Section 5.1: every hypothesis tested, with its numbers.

The paper prints sigma0 and sigma0,comp next to p0, l0, p0,comp and l0,comp. Our start
poses and lengths agree with the printed ones to about 1 mm, but the swivel angles of
Eq. (3) at those poses differ from the printed ones by 0.04-0.11 rad, nearly the same
offset per pulley at both poses, far beyond what rounding explains. This script tests the
explanations we could think of and writes, for each one, the swivel angles it predicts
at both start poses next to the printed ones.

Hypotheses (code, what is changed):

* ``base``   Eq. (3) itself, at our equilibria and at the printed (rounded) poses;
  the rounding band is the change of sigma that the 3-decimal rounding of the printed
  pose and sigma can explain.
* ``a``  other rotation conventions for the platform, applied to the printed angles;
* ``b``  sigma from other vectors of the pulley plane (rho, t, B - D, A - C);
* ``c``  the attachment point 3 as printed (+0.211): at our poses, and at the printed
  robot's own stable equilibria;
* ``d``  a constant encoder zero offset per pulley (fitted to both poses);
* ``e``  the swivel axis through a point displaced from D_i (in the plane normal to
  k_i), fitted per pulley to both poses exactly, and the best fit within |delta| <= r_i;
* ``f``  sign and axis conventions of the pulley frame: sigma about -k (i or j flipped),
  i and j swapped, the frame matrix read by columns;
* ``g``  the swivel plane through P or G instead of A_i;
* ``h``  a tilt of the swivel axis k_i (two angles per pulley), best fit within a bound;
* ``i``  the pose that matches the printed sigma0 and l0 together (6 equations in 6
  unknowns): how far it is from the equilibrium, and its static residual.

Output: ``data/results/sigma0_study.csv``, one row per (hypothesis, variant, pose,
cable): sigma (model), sigma_paper, offset = wrap(sigma - sigma_paper), l, l_paper,
l_diff, residual_N (max |J^T T - W| at that pose under the start tension, N or N m;
empty where not defined), param / param_value (the fitted or derived parameter of the
hypothesis, per cable or per pose). ``data/results/sigma0_study.json`` holds the inputs
(robot files, tensions, starts, seed), the library version and git revision, and a few
scalar results; ``data/results/sigma0_study.meta.json`` the input digest
(experiments/_provenance.py): when the inputs are unchanged the script returns at once and
writes nothing (``--force`` reruns).

Run: ``python experiments/sigma0_study.py`` (about 2 s).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import pathlib
import sys

import numpy as np
from scipy.optimize import least_squares

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cdprlib  # noqa: E402
from cdprlib.fgs import wrap_angle  # noqa: E402
from cdprlib.kinematics import dsigma_dp  # noqa: E402
from cdprlib.paperdata import read_paper_values  # noqa: E402
from cdprlib.rotation import angles_from_rotation, rotation_distance  # noqa: E402
from cdprlib.statics import static_residual, wrench_residual  # noqa: E402
from cdprlib.studies import atomic_write_text, code_version  # noqa: E402

sys.path.insert(0, str(ROOT / "experiments"))
from _provenance import Provenance  # noqa: E402

ROBOT = ROOT / "data" / "robots" / "cablecon2019.toml"
ROBOT_PRINTED = ROOT / "data" / "robots" / "cablecon2019_as_printed.toml"
PAPER = ROOT / "data" / "paper" / "section5.csv"

#: start pose -> (tension key, printed sigma key, printed l key) in section5.csv
POSES = {
    "p0": ("T0", "sigma0", "l0"),
    "p0_comp": ("T0_pert", "sigma0_comp", "l0_comp"),
}
FIELDS = ["hypothesis", "variant", "pose", "cable", "sigma", "sigma_paper", "offset",
          "l", "l_paper", "l_diff", "residual_N", "param", "param_value"]


# --- rotations about the base axes, for the conventions of hypothesis (a) --------------

def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _axis_angle(axis, angle):
    """Rotation matrix about a unit axis (Rodrigues), (3, 3)."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


#: hypothesis (a): name -> R(phi, theta, chi); the first is the library's (Sec. 2.1).
CONVENTIONS = {
    "Rx(phi) Ry(theta) Rz(chi), the library's": lambda f, t, c: _rx(f) @ _ry(t) @ _rz(c),
    "(Rx Ry Rz)^T": lambda f, t, c: (_rx(f) @ _ry(t) @ _rz(c)).T,
    "Rz(chi) Ry(theta) Rx(phi)": lambda f, t, c: _rz(c) @ _ry(t) @ _rx(f),
    "Rz(phi) Ry(theta) Rx(chi)": lambda f, t, c: _rz(f) @ _ry(t) @ _rx(c),
    "R = I (no rotation)": lambda f, t, c: np.eye(3),
}


def swivel_angle(frames, v):
    """Eq. (3) for a vector v (n, 3) of each pulley plane: atan2(j . v, i . v), (n,)."""
    return np.arctan2(np.einsum("nk,nk->n", frames[:, 1], v), np.einsum("nk,nk->n", frames[:, 0], v))


class Study:
    """Holds the robot, the paper's values and the start equilibria; collects CSV rows."""

    def __init__(self, starts: int, seed: int):
        self.robot = cdprlib.load_robot(ROBOT)
        self.printed = cdprlib.load_robot(ROBOT_PRINTED)
        self.pv = read_paper_values(PAPER)
        self.starts, self.seed = starts, seed
        self.eq = {}  # pose key -> our stable equilibrium (Eq. 9)
        for key, (tkey, _, _) in POSES.items():
            stable = [e for e in cdprlib.static_equilibria(self.robot, self.pv[tkey], starts=starts, seed=seed)
                      if e.stable]
            if len(stable) != 1:
                raise RuntimeError(f"{key}: expected one stable equilibrium, found {len(stable)}")
            self.eq[key] = stable[0]
        self.rows: list[dict] = []
        self.summary: dict = {}

    # -- helpers ---------------------------------------------------------------------
    def tension(self, key):
        return self.pv[POSES[key][0]]

    def sigma_paper(self, key):
        return self.pv[POSES[key][1]]

    def l_paper(self, key):
        return self.pv[POSES[key][2]]

    def kin(self, key, robot=None):
        return cdprlib.inverse_kinematics(robot or self.robot, self.eq[key].pose)

    def residual(self, robot, pose, key) -> float:
        """max |J^T T - W| (N, N m) at ``pose`` under the start tension of ``key``."""
        kin = cdprlib.inverse_kinematics(robot, pose)
        return float(np.abs(wrench_residual(robot, kin, self.tension(key))).max())

    def add(self, hyp, variant, key, sigma, l=None, residual=None, param="", param_value=None):
        """One row per cable. ``param_value`` is a scalar (per pose) or (n,) (per cable)."""
        sp, lp = self.sigma_paper(key), self.l_paper(key)
        off = wrap_angle(np.asarray(sigma) - sp)
        pvals = np.broadcast_to(np.nan if param_value is None else param_value, sp.shape)
        for i in range(self.robot.n):
            self.rows.append({
                "hypothesis": hyp, "variant": variant, "pose": key, "cable": i + 1,
                "sigma": float(sigma[i]), "sigma_paper": float(sp[i]), "offset": float(off[i]),
                "l": "" if l is None else float(l[i]), "l_paper": float(lp[i]),
                "l_diff": "" if l is None else float(l[i] - lp[i]),
                "residual_N": "" if residual is None else residual,
                "param": param, "param_value": "" if np.isnan(pvals[i]) else float(pvals[i]),
            })

    # -- the hypotheses ----------------------------------------------------------------
    def base(self):
        """Eq. (3) at our equilibria and at the printed poses; the rounding band."""
        for key in POSES:
            kin = self.kin(key)
            # 3-decimal rounding: +-0.0005 on each printed pose coordinate (linearised,
            # worst case) plus +-0.0005 on the printed sigma itself.
            band = 0.0005 * np.abs(dsigma_dp(kin)).sum(-1) + 0.0005
            self.add("base", "Eq. (3) at our equilibrium", key, kin.sigma, kin.l,
                     self.eq[key].residual_max, "rounding band (rad)", band)
            p = self.pv[key]
            kp = cdprlib.inverse_kinematics(self.robot, p)
            self.add("base", "Eq. (3) at the printed pose", key, kp.sigma, kp.l,
                     self.residual(self.robot, p, key))

    def a_rotation_conventions(self):
        for key in POSES:
            p = self.pv[key]
            for name, fn in CONVENTIONS.items():
                # The same rotation in the library's angles, so that the library's IK applies.
                eps = angles_from_rotation(fn(*p[3:]))
                pose = np.concatenate([p[:3], eps])
                kin = cdprlib.inverse_kinematics(self.robot, pose)
                self.add("a", name, key, kin.sigma, kin.l, self.residual(self.robot, pose, key))

    def b_inplane_vectors(self):
        F = self.robot.frames
        for key in POSES:
            k = self.kin(key)
            b = k.a - k.rho  # B_i = A_i - rho_i (Eq. 5)
            c = self.robot.d + self.robot.radius[:, None] * k.u  # C_i = D_i + r_i u_i
            for name, v in (("A - D (Eq. 3)", k.a - self.robot.d), ("rho = A - B", k.rho),
                            ("t (cable direction)", k.t), ("B - D", b - self.robot.d),
                            ("A - C", k.a - c)):
                self.add("b", name, key, swivel_angle(F, v), k.l)

    def c_printed_attachment(self):
        for key in POSES:
            pose = self.eq[key].pose
            kin = cdprlib.inverse_kinematics(self.printed, pose)
            self.add("c", "printed a'_3, at our equilibrium", key, kin.sigma, kin.l,
                     self.residual(self.printed, pose, key))
            stable = [e for e in cdprlib.static_equilibria(self.printed, self.tension(key),
                                                           starts=self.starts, seed=self.seed) if e.stable]
            for j, e in enumerate(stable):
                dist = float(np.linalg.norm(e.pose[:3] - self.pv[key][:3]))
                self.add("c", f"printed a'_3, at its stable equilibrium {j + 1}", key, e.sigma, e.l,
                         e.residual_max, "distance of P from the printed pose (m)", dist)

    def d_encoder_offset(self):
        off = {key: wrap_angle(self.kin(key).sigma - self.sigma_paper(key)) for key in POSES}
        c = 0.5 * (off["p0"] + off["p0_comp"])  # least squares over the two poses
        self.summary["d_fitted_offset_rad"] = c.tolist()
        for key in POSES:
            kin = self.kin(key)
            self.add("d", "one offset per pulley, fitted to both poses", key,
                     kin.sigma - c, kin.l, None, "fitted offset (rad)", c)
            # fitted at p0 only, predicted at p0,comp (and vice versa)
            other = "p0_comp" if key == "p0" else "p0"
            self.add("d", "offset fitted at the other pose only", key, kin.sigma - off[other], kin.l,
                     None, "fitted offset (rad)", off[other])

    def e_axis_offset(self):
        """sigma about an axis through D_i + delta (delta normal to k_i), fitted per pulley."""
        F, robot = self.robot.frames, self.robot
        v = {key: self.kin(key).a - robot.d for key in POSES}
        target = {key: self.sigma_paper(key) for key in POSES}
        delta = np.zeros((robot.n, 3))
        norms = np.zeros(robot.n)
        best_in_disc = {key: np.zeros(robot.n) for key in POSES}
        disc_delta = np.zeros((robot.n, 3))
        for i in range(robot.n):
            fi, fj = F[i, 0], F[i, 1]

            def sig_i(dxy, key):
                w = v[key][i] - (dxy[0] * fi + dxy[1] * fj)
                return np.arctan2(fj @ w, fi @ w)

            def res(dxy):
                return [wrap_angle(sig_i(dxy, k) - target[k][i]) for k in POSES]

            sol = least_squares(res, np.zeros(2), xtol=1e-14, ftol=1e-14, gtol=1e-14)
            delta[i] = sol.x[0] * fi + sol.x[1] * fj
            norms[i] = np.linalg.norm(sol.x)
            # best fit (smallest worst-case mismatch) with |delta| <= r_i: a polar grid
            r = robot.radius[i]
            rr, th = np.meshgrid(np.linspace(0, r, 101), np.linspace(-np.pi, np.pi, 721))
            grid = np.stack([rr.ravel() * np.cos(th.ravel()), rr.ravel() * np.sin(th.ravel())], -1)
            err = np.max([np.abs(wrap_angle(np.arctan2((v[k][i] - grid @ np.stack([fi, fj]))
                                                       @ fj, (v[k][i] - grid @ np.stack([fi, fj])) @ fi)
                                            - target[k][i])) for k in POSES], axis=0)
            g = grid[np.argmin(err)]
            disc_delta[i] = g[0] * fi + g[1] * fj
            for k in POSES:
                best_in_disc[k][i] = sig_i(g, k)
        self.summary["e_axis_offset_m"] = norms.tolist()
        moved = dataclasses.replace(robot, d=robot.d + delta, name="axis_offset")
        for key in POSES:
            sig = swivel_angle(F, v[key] - delta)
            kin = cdprlib.inverse_kinematics(moved, self.eq[key].pose)  # the whole pulley moved
            self.add("e", "axis through D + delta, exact fit", key, sig, kin.l,
                     self.residual(moved, self.eq[key].pose, key), "|delta| (m)", norms)
            moved_r = dataclasses.replace(robot, d=robot.d + disc_delta, name="axis_offset_r")
            kin_r = cdprlib.inverse_kinematics(moved_r, self.eq[key].pose)
            self.add("e", "axis through D + delta, best fit with |delta| <= r_i", key, best_in_disc[key], kin_r.l,
                     None, "|delta| (m)", np.linalg.norm(disc_delta, axis=1))

    def f_frame_conventions(self):
        F = self.robot.frames
        for key in POSES:
            k = self.kin(key)
            v = k.a - self.robot.d
            ci, cj = np.einsum("nk,nk->n", F[:, 0], v), np.einsum("nk,nk->n", F[:, 1], v)
            for name, s in (("-sigma (measured about -k)", np.arctan2(-cj, ci)),
                            ("pi - sigma (i reversed)", np.arctan2(cj, -ci)),
                            ("sigma + pi (i and j reversed)", np.arctan2(-cj, -ci)),
                            ("pi/2 - sigma (i and j swapped)", np.arctan2(ci, cj)),
                            ("sigma - pi/2 (swapped, about -k)", np.arctan2(-ci, cj))):
                self.add("f", name, key, s, k.l)
            # the pulley frame matrix read by columns instead of rows: a different pulley
            cols = np.swapaxes(F, -1, -2)
            rb = dataclasses.replace(self.robot, frames=cols, name="frames_by_columns")
            kin = cdprlib.inverse_kinematics(rb, self.eq[key].pose, check=False)
            self.add("f", "Table 1 frame read by columns", key, kin.sigma, kin.l)

    def g_other_points(self):
        F = self.robot.frames
        for key in POSES:
            k = self.kin(key)
            P = k.poses[:3]
            G = P + k.g_rel
            for name, pt in (("P", P), ("G", G)):
                self.add("g", f"pulley plane through {name}", key,
                         swivel_angle(F, pt[None, :] - self.robot.d))

    def h_axis_tilt(self, bounds=(0.05, 0.5)):
        """The swivel axis k_i tilted by (alpha about i_i, beta about j_i), fitted per pulley.

        For each bound b, the best fit (least squares over both poses) with |alpha|, |beta|
        <= b: b = 0.05 rad is a mounting error of a few degrees, b = 0.5 rad is far beyond
        any plausible one. Multi-start over a 5 x 5 grid inside the bound.
        """
        robot = self.robot
        F = robot.frames
        v = {key: self.kin(key).a - robot.d for key in POSES}
        self.summary["h_tilt_bounds_rad"] = list(bounds)
        self.summary["h_axis_tilt_rad"] = {}
        for bound in bounds:
            tilted = F.copy()
            tilt = np.zeros(robot.n)
            for i in range(robot.n):
                def frame(ab, i=i):
                    Q = _axis_angle(F[i, 0], ab[0]) @ _axis_angle(F[i, 1], ab[1])
                    return F[i] @ Q.T  # rows i', j', k' = Q i, Q j, Q k

                def res(ab, i=i):
                    Fi = frame(ab)
                    return [wrap_angle(np.arctan2(Fi[1] @ v[k][i], Fi[0] @ v[k][i]) - self.sigma_paper(k)[i])
                            for k in POSES]

                g = np.linspace(-bound, bound, 5)
                sols = [least_squares(res, np.array([a, b]), bounds=(-bound, bound),
                                      xtol=1e-14, ftol=1e-14, gtol=1e-14) for a in g for b in g]
                best = min(sols, key=lambda s: (round(s.cost, 14), np.linalg.norm(s.x)))
                tilted[i] = frame(best.x)
                tilt[i] = float(np.arccos(np.clip(tilted[i, 2] @ F[i, 2], -1, 1)))
            self.summary["h_axis_tilt_rad"][str(bound)] = tilt.tolist()
            rt = dataclasses.replace(robot, frames=tilted, name="tilted_axes")
            for key in POSES:
                kin = cdprlib.inverse_kinematics(rt, self.eq[key].pose)
                self.add("h", f"tilted axes, |alpha|, |beta| <= {bound} rad", key,
                         kin.sigma, kin.l, self.residual(rt, self.eq[key].pose, key),
                         "tilt of k_i (rad)", tilt)

    def i_kinematic_pose(self):
        """The pose with sigma(p) = printed sigma and l(p) = printed l (Eqs. 3 and 8 only)."""
        robot = self.robot
        for key in POSES:
            sp, lp = self.sigma_paper(key), self.l_paper(key)

            def res(p):
                kin = cdprlib.inverse_kinematics(robot, p)
                return np.concatenate([wrap_angle(kin.sigma - sp), kin.l - lp])

            sol = least_squares(res, self.eq[key].pose, xtol=1e-15, ftol=1e-15, gtol=1e-15)
            p = sol.x
            kin = cdprlib.inverse_kinematics(robot, p)
            dpos = float(np.linalg.norm(p[:3] - self.eq[key].pose[:3]))
            drot = float(rotation_distance(p[3:], self.eq[key].pose[3:]))
            f3 = float(np.abs(static_residual(robot, kin)).max())
            self.summary[f"i_{key}"] = {
                "pose": p.tolist(), "fit_residual": float(np.abs(sol.fun).max()),
                "position_distance_m": dpos, "rotation_distance_rad": drot,
                "wrench_residual_N": self.residual(robot, p, key), "F3_max": f3,
            }
            self.add("i", "pose fitted to the printed sigma and l", key, kin.sigma, kin.l,
                     self.residual(robot, p, key), "distance of P from the equilibrium (m)", dpos)

    def run(self):
        self.base()
        self.a_rotation_conventions()
        self.b_inplane_vectors()
        self.c_printed_attachment()
        self.d_encoder_offset()
        self.e_axis_offset()
        self.f_frame_conventions()
        self.g_other_points()
        self.h_axis_tilt()
        self.i_kinematic_pose()
        return self


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=400, help="multi-start size for the equilibria")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "data" / "results" / "sigma0_study.csv"))
    ap.add_argument("--force", action="store_true", help="rerun even if the inputs are unchanged")
    args = ap.parse_args(argv)

    out = pathlib.Path(args.out)
    prov = Provenance("sigma0_study", script=__file__, data=[ROBOT, ROBOT_PRINTED, PAPER],
                      params={"starts": args.starts, "seed": args.seed}, results_dir=out.parent)
    if prov.is_fresh([out, out.with_suffix(".json")]) and not args.force:
        return 0

    study = Study(args.starts, args.seed).run()
    out.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, lineterminator="\n")
    w.writeheader()
    for row in study.rows:
        w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(out, buf.getvalue())
    meta = {
        "script": "experiments/sigma0_study.py",
        "cdprlib_version": cdprlib.__version__,
        "git_revision": code_version()["git"],
        "robot": str(ROBOT.relative_to(ROOT)),
        "robot_printed": str(ROBOT_PRINTED.relative_to(ROOT)),
        "paper_values": str(PAPER.relative_to(ROOT)),
        "tensions_N": {k: study.tension(k).tolist() for k in POSES},
        "starts": args.starts,
        "seed": args.seed,
        "equilibria": {k: {"pose": e.pose.tolist(), "l": e.l.tolist(), "sigma": e.sigma.tolist()}
                       for k, e in study.eq.items()},
        "summary": study.summary,
    }
    atomic_write_text(out.with_suffix(".json"), json.dumps(meta, indent=2) + "\n")
    prov.write_meta(extra={"script": "experiments/sigma0_study.py",
                           "outputs": [out.name, out.with_suffix(".json").name], "rows": len(study.rows)})
    print(f"wrote {out} ({len(study.rows)} rows), {out.with_suffix('.json').name} and {prov.meta_path.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
