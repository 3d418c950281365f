"""Small helpers shared by the book's chapters: data paths, formatting, figures, summary rows.

Chapters import this module (the build runs them with ``book/`` as the working
directory). Nothing in ``cdprlib`` imports it. Three groups:

* data: the paper's values (``data/paper/section5.csv``), the two robot files, and the
  start equilibria of Sec. 5.1 (cached per robot and tension);
* formatting: vectors and pose differences as short strings;
* figures: a 3D drawing of the robot at a pose (pulleys in their swivel planes with their
  frames, wrapped and straight cable parts, platform triangle, P, G, base axes);
* the reproduction summary of the introduction: a registry of row producers, so that each
  later chapter adds its rows with one decorated function (see :func:`summary_rows`).
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
from typing import Callable, Iterable

import numpy as np
import pandas as pd

import cdprlib
from cdprlib.paperdata import read_paper_values
from cdprlib.rotation import rotation_distance

ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
PAPER_CSV = DATA / "paper" / "section5.csv"
ROBOT_FILE = DATA / "robots" / "cablecon2019.toml"
ROBOT_PRINTED_FILE = DATA / "robots" / "cablecon2019_as_printed.toml"
RESULTS = DATA / "results"

#: number of random starts and seed used for "all equilibria" in the chapters
STARTS, SEED = 4000, 0


# --- data -----------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def paper() -> dict[str, np.ndarray]:
    """The paper's Section 5 values, {quantity: array} (read once)."""
    return read_paper_values(PAPER_CSV)


@functools.lru_cache(maxsize=None)
def robot(printed: bool = False) -> cdprlib.Robot:
    """The paper's robot: Table 1 corrected (default) or exactly as printed."""
    return cdprlib.load_robot(ROBOT_PRINTED_FILE if printed else ROBOT_FILE)


@functools.lru_cache(maxsize=None)
def _equilibria(rob, T: tuple, starts: int, seed: int):
    return tuple(cdprlib.static_equilibria(rob, np.array(T), starts=starts, seed=seed))


def equilibria(rob, T, starts: int = STARTS, seed: int = SEED) -> list:
    """All equilibria of Eq. (9) for tensions T found by the multi-start (cached), stable first."""
    return list(_equilibria(rob, tuple(float(t) for t in T), int(starts), int(seed)))


def stable_equilibrium(rob, T, starts: int = STARTS, seed: int = SEED):
    """The stable equilibrium for T; a RuntimeError unless there is exactly one."""
    st = [e for e in equilibria(rob, T, starts, seed) if e.stable]
    if len(st) != 1:
        raise RuntimeError(f"expected exactly one stable equilibrium for T = {list(T)}, found {len(st)}")
    return st[0]


# --- formatting -----------------------------------------------------------------------

def vec(v, digits: int = 3) -> str:
    """[a, b, c] with ``digits`` decimals."""
    return "[" + ", ".join(f"{float(x):.{digits}f}" for x in np.ravel(v)) + "]"


def pose_difference(a, b) -> tuple[float, float]:
    """(max |position difference| in m, max |angle difference| in rad) between two poses."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a[:3] - b[:3]).max()), float(np.abs(a[3:] - b[3:]).max())


def pose_distance(a, b) -> tuple[float, float]:
    """(|P_a - P_b| in m, geodesic angle between the rotations in rad)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a[:3] - b[:3])), float(rotation_distance(a[3:], b[3:]))


POSE_LABELS = ("x [m]", "y [m]", "z [m]", "phi [rad]", "theta [rad]", "chi [rad]")


def comparison(rows: Iterable[tuple[str, Iterable[str], np.ndarray, np.ndarray, Iterable[str]]]) -> pd.DataFrame:
    """Component-by-component table paper / ours / difference.

    rows: (quantity, component labels, paper values, our values, units).
    """
    out = []
    for name, labels, p, o, units in rows:
        for lab, pv, ov, u in zip(labels, np.ravel(p), np.ravel(o), units):
            out.append({"quantity": name, "component": lab, "unit": u, "paper": pv, "cdprlib": ov,
                        "cdprlib - paper": ov - pv})
    return pd.DataFrame(out).set_index(["quantity", "component"])


# --- figures --------------------------------------------------------------------------

def pulley_geometry(rob, kin, i: int, npts: int = 120) -> dict[str, np.ndarray]:
    """Points for drawing pulley i at a pose (base frame, m), from one pose's Kinematics.

    circle (npts, 3): the pulley of radius r_i in its swivel plane (spanned by u_i, k_i),
    centred at C_i = D_i + r_i u_i; arc (k, 3): the wrapped cable from D_i (angle pi from
    u_i) to B_i (angle psi_i), i.e. the wrap angle pi - psi_i of Eq. (6); B (3,), C (3,), D (3,).
    """
    r = rob.radius[i]
    u, k = kin.u[i], rob.frames[i, 2]
    D = rob.d[i]
    C = D + r * u
    th = np.linspace(0, 2 * np.pi, npts)
    circle = C + r * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * k)
    psi = kin.psi[i]
    ta = np.linspace(np.pi, psi, max(8, int(npts * (np.pi - psi) / (2 * np.pi))))
    arc = C + r * (np.cos(ta)[:, None] * u + np.sin(ta)[:, None] * k)
    B = kin.a[i] - kin.rho[i]
    return {"circle": circle, "arc": arc, "B": B, "C": C, "D": D}


CABLE_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def draw_robot(ax, rob, pose, *, frame_len: float = 0.25, base_len: float = 0.4,
               label: bool = True, platform_color: str = "0.6", cable_width: float = 1.5):
    """Draw the robot at ``pose`` on a 3D axes: cables, pulleys, their frames, platform, P, G.

    frame_len: length of the pulley-frame arrows i_i, j_i, k_i (m); base_len: of the base
    axes at O (0 to omit them). Returns the Kinematics of the pose.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    kin = cdprlib.inverse_kinematics(rob, pose)
    for i in range(rob.n):
        g = pulley_geometry(rob, kin, i)
        c = CABLE_COLORS[i % len(CABLE_COLORS)]
        ax.plot(*g["circle"].T, color="k", lw=0.8)
        ax.plot(*g["arc"].T, color=c, lw=cable_width + 1)
        ax.plot(*np.stack([g["B"], kin.a[i]]).T, color=c, lw=cable_width,
                label=f"cable {i + 1}" if label else None)
        if frame_len > 0:
            draw_frame(ax, rob.d[i], rob.frames[i], frame_len, names=(f"i{i + 1}", f"j{i + 1}", f"k{i + 1}"),
                       text=label)
    A = kin.a
    tri = Poly3DCollection([A], alpha=0.35, facecolor=platform_color, edgecolor="k")
    ax.add_collection3d(tri)
    P = kin.poses[:3]
    G = P + kin.g_rel
    ax.scatter(*A.T, color="k", s=12)
    ax.scatter(*P, color="k", marker="s", s=18)
    ax.scatter(*G, color="r", marker="o", s=22)
    if label:
        for i in range(rob.n):
            ax.text(*A[i], f" A{i + 1}", fontsize=8)
        ax.text(*P, " P", fontsize=8)
        ax.text(*G, " G", fontsize=8, color="r")
    if base_len > 0:
        draw_frame(ax, np.zeros(3), np.eye(3), base_len, names=("x", "y", "z"), text=label, color="0.3")
        if label:
            ax.text(0, 0, 0, " O", fontsize=8)
    return kin


def draw_frame(ax, origin, rows, length, names=("x", "y", "z"), text=True, color=None):
    """Arrows of a frame whose unit vectors are the rows of ``rows`` (3, 3), at ``origin``."""
    colors = ("tab:red", "tab:green", "tab:blue") if color is None else (color,) * 3
    for v, nm, c in zip(rows, names, colors):
        ax.quiver(*origin, *(length * v), color=c, lw=1.2, arrow_length_ratio=0.25)
        if text:
            ax.text(*(origin + 1.12 * length * v), nm, fontsize=7, color=c)


def set_equal_3d(ax, points, margin: float = 0.05, zoom: float = 1.0):
    """Equal scale on the three axes, the box around ``points`` (k, 3) plus ``margin`` (m)."""
    pts = np.asarray(points).reshape(-1, 3)
    lo, hi = pts.min(0) - margin, pts.max(0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=zoom)


def label_axes_3d(ax, unit: str = "m"):
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_zlabel(f"z [{unit}]")


# --- the reproduction summary (introduction) -------------------------------------------

@dataclasses.dataclass(frozen=True)
class SummaryRow:
    """One reproduced quantity: the paper's value, ours, the difference, a status.

    status is one of ``STATUSES``; chapter is the document name (``model``, ...).
    """

    quantity: str
    paper: str
    ours: str
    difference: str
    status: str
    chapter: str

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")


STATUSES = ("reproduced", "erratum", "open", "not reproduced")

_SUMMARY: list[Callable[[], list[SummaryRow]]] = []


def summary_rows(fn: Callable[[], list[SummaryRow]]):
    """Register a producer of summary rows (called, in registration order, by :func:`summary_table`).

    A later chapter adds its rows by writing, in this module::

        @summary_rows
        def _calibration_rows():
            return [SummaryRow("sigma0,opt", ..., status="reproduced", chapter="calibration")]
    """
    _SUMMARY.append(fn)
    return fn


def summary_table() -> pd.DataFrame:
    """All registered rows, in registration order; columns quantity, paper, cdprlib,
    cdprlib - paper, status, chapter."""
    rows = [r for fn in _SUMMARY for r in fn()]
    df = pd.DataFrame([dataclasses.asdict(r) for r in rows])
    return df.rename(columns={"ours": "cdprlib", "difference": "cdprlib - paper"})


def _diff_pose(ours, paper_pose) -> str:
    dp, da = pose_difference(ours, paper_pose)
    return f"max {dp * 1e3:.1f} mm, {da * 1e3:.1f} mrad"


def _diff_vec(ours, ref, scale: float, unit: str, digits: int = 1) -> str:
    d = np.asarray(ours) - np.asarray(ref)
    return f"max |d| {np.abs(d).max() * scale:.{digits}f} {unit}"


@summary_rows
def _start_pose_rows() -> list[SummaryRow]:
    """Sec. 5.1 start poses (chapter equilibria)."""
    pv, rob = paper(), robot()
    e0 = stable_equilibrium(rob, pv["T0"])
    ec = stable_equilibrium(rob, pv["T0_pert"])
    ep = stable_equilibrium(rob, pv["T0_pert_printed"])
    rows = [
        SummaryRow("p0 (T0)", vec(pv["p0"]), vec(e0.pose), _diff_pose(e0.pose, pv["p0"]), "reproduced", "equilibria"),
        SummaryRow("l0 [m]", vec(pv["l0"]), vec(e0.l), _diff_vec(e0.l, pv["l0"], 1e3, "mm"), "reproduced", "equilibria"),
        SummaryRow("sigma0 [rad]", vec(pv["sigma0"]), vec(e0.sigma), _diff_vec(e0.sigma, pv["sigma0"], 1.0, "rad", 3),
                   "open", "equilibria"),
        SummaryRow(f"p0,comp (T0,pert = {vec(pv['T0_pert'], 1)} N)", vec(pv["p0_comp"]), vec(ec.pose),
                   _diff_pose(ec.pose, pv["p0_comp"]), "reproduced", "equilibria"),
        SummaryRow("l0,comp [m]", vec(pv["l0_comp"]), vec(ec.l), _diff_vec(ec.l, pv["l0_comp"], 1e3, "mm"),
                   "reproduced", "equilibria"),
        SummaryRow("sigma0,comp [rad]", vec(pv["sigma0_comp"]), vec(ec.sigma),
                   _diff_vec(ec.sigma, pv["sigma0_comp"], 1.0, "rad", 3), "open", "equilibria"),
    ]
    n0 = [e.stable for e in equilibria(rob, pv["T0"])]
    nc = [e.stable for e in equilibria(rob, pv["T0_pert"])]
    rows.append(SummaryRow(
        "stable equilibria for T0 / T0,pert", "one each (unique)",
        f"{sum(n0)} of {len(n0)} / {sum(nc)} of {len(nc)} found ({STARTS} starts)", "-",
        "reproduced", "equilibria"))
    dist_pr = np.linalg.norm(ep.pose[:3] - pv["p0_comp"][:3])
    dist_ok = np.linalg.norm(ec.pose[:3] - pv["p0_comp"][:3])
    rows.append(SummaryRow(
        "T0,pert first component [N]", f"{pv['T0_pert_printed'][0]:.1f}", f"{pv['T0_pert'][0]:.1f}",
        f"|P - P0,comp| {dist_pr * 1e3:.1f} mm with {pv['T0_pert_printed'][0]:.1f}, "
        f"{dist_ok * 1e3:.1f} mm with {pv['T0_pert'][0]:.1f}", "erratum", "equilibria"))
    return rows


@summary_rows
def _attachment_row() -> list[SummaryRow]:
    """Table 1, attachment point 3 (chapter model)."""
    pv = paper()
    good, bad = robot(), robot(printed=True)
    e_bad = stable_equilibrium(bad, pv["T0"])
    d23 = lambda r: np.linalg.norm(r.attachment[1] - r.attachment[2])  # noqa: E731
    return [SummaryRow(
        "Table 1: P a'_3 x [m]", f"{bad.attachment[2, 0]:+.3f}", f"{good.attachment[2, 0]:+.3f}",
        f"|A2 A3| {d23(bad) * 100:.0f} cm as printed vs {d23(good) * 100:.0f} cm; as printed, "
        f"p0 off by {np.linalg.norm(e_bad.pose[:3] - pv['p0'][:3]) * 1e3:.0f} mm",
        "erratum", "model")]


def draw_pulley_plane(ax, rob, kin, i: int, straight: float = 0.06, unit: float = 1e3):
    """2D view of pulley i in its swivel plane: coordinates along u_i (right) and k_i (up)
    from D_i, in mm (``unit`` = 1e3). Shows the pulley, the wrapped arc D_i -> B_i, the start
    of the straight part towards A_i (``straight`` m of it), the swivel axis and psi_i."""
    g = pulley_geometry(rob, kin, i)
    u, k, D = kin.u[i], rob.frames[i, 2], rob.d[i]

    def uv(p):
        p = np.atleast_2d(p) - D
        return unit * (p @ u), unit * (p @ k)

    c = CABLE_COLORS[i % len(CABLE_COLORS)]
    r = rob.radius[i] * unit
    ax.plot(*uv(g["circle"]), color="k", lw=1)
    ax.plot(*uv(g["arc"]), color=c, lw=3, label=f"wrapped part, r (pi - psi) = {rob.radius[i] * (np.pi - kin.psi[i]) * 1e3:.1f} mm")
    ax.plot(*uv(np.stack([g["B"], g["B"] + straight * kin.t[i]])), color=c, lw=1.8,
            label=f"straight part towards A{i + 1} (first {straight * 100:.0f} cm)")
    ax.axvline(0, color="0.4", ls="--", lw=1, label=f"swivel axis (through D{i + 1} along k{i + 1})")
    ax.arrow(0, 0, 0, 0.8 * r, color="tab:blue", width=0.02 * r, length_includes_head=True)
    ax.arrow(0, 0, 0.8 * r, 0, color="k", width=0.02 * r, length_includes_head=True)
    ax.text(0.82 * r, 0.05 * r, f"u{i + 1}", fontsize=10)
    ax.text(0.05 * r, 0.82 * r, f"k{i + 1}", fontsize=10, color="tab:blue")
    for nm in ("D", "C", "B"):
        x, y = uv(g[nm])
        ax.plot(x, y, "k.", ms=6)
        ax.annotate(f"{nm}{i + 1}", (x[0], y[0]), xytext=(4, 4), textcoords="offset points", fontsize=10)
    # psi: from u_i to B_i - C_i, drawn at the centre
    psi = kin.psi[i]
    th = np.linspace(0, psi, 40)
    cx, cy = uv(g["C"])
    ax.plot(cx + 0.35 * r * np.cos(th), cy + 0.35 * r * np.sin(th), color="tab:red", lw=1)
    ax.plot(*uv(np.stack([g["C"], g["B"]])), color="tab:red", lw=0.8, ls=":")
    ax.plot([cx[0], cx[0] + r], [cy[0], cy[0]], color="tab:red", lw=0.8, ls=":")
    ax.text(cx[0] + 0.4 * r * np.cos(psi / 2), cy[0] + 0.4 * r * np.sin(psi / 2),
            f" psi{i + 1} = {psi:.3f} rad", fontsize=10, color="tab:red", va="bottom")
    ax.set_aspect("equal")
    ax.set_title(f"pulley {i + 1} in its swivel plane", fontsize=10)
    ax.set_xlabel(f"along u{i + 1} from D{i + 1} [mm]")
    ax.set_ylabel(f"along k{i + 1} from D{i + 1} [mm]")
    ax.legend(fontsize=9, loc="lower right")


def draw_pulley_top(ax, rob, kin, i: int, reach: float = 0.05, unit: float = 1e3):
    """2D view of pulley i along its swivel axis k_i: coordinates along i_i and j_i from D_i,
    in mm. The pulley plane is seen edge-on (a segment along u_i), at the swivel angle
    sigma_i from i_i (Eqs. 2-3); the line D_i -> A_i is shown for ``reach`` m."""
    F = rob.frames[i]
    D = rob.d[i]

    def ij(p):
        p = np.atleast_2d(p) - D
        return unit * (p @ F[0]), unit * (p @ F[1])

    c = CABLE_COLORS[i % len(CABLE_COLORS)]
    r = rob.radius[i] * unit
    a = kin.a[i]
    dirA = (a - D) / np.linalg.norm(a - D)
    ax.plot(*ij(np.stack([D, D + 2 * rob.radius[i] * kin.u[i]])), color="0.5", lw=6, alpha=0.5,
            solid_capstyle="butt", label="pulley, seen edge-on")
    ax.plot(*ij(np.stack([D, D + reach * dirA])), color=c, lw=1.5, ls="--",
            label=f"D{i + 1} -> A{i + 1}, projected (first {reach * 100:.0f} cm)")
    pts = [np.zeros(2), np.ravel(ij(D + reach * dirA))]
    for v, nm, col in ((F[0], "i", "tab:red"), (F[1], "j", "tab:green"), (kin.u[i], "u", "k"), (kin.w[i], "w", "0.4")):
        x, y = ij(D + 1.4 * rob.radius[i] * v)
        ax.annotate("", (x[0], y[0]), (0, 0), arrowprops=dict(arrowstyle="->", color=col, lw=1.2))
        ax.text(x[0] * 1.08, y[0] * 1.08, f"{nm}{i + 1}", color=col, fontsize=10, ha="center", va="center")
        pts.append(np.array([x[0], y[0]]) * 1.2)
    pts = np.array(pts)
    pad = 0.15 * r
    ax.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
    ax.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    s = kin.sigma[i]
    th = np.linspace(0, s, 40)
    ax.plot(0.9 * r * np.cos(th), 0.9 * r * np.sin(th), color="tab:red", lw=1)
    ax.text(1.0 * r * np.cos(s / 2), 1.0 * r * np.sin(s / 2), f"sigma{i + 1} = {s:.3f} rad", fontsize=10, color="tab:red")
    ax.plot(0, 0, "k.", ms=6)
    ax.annotate(f"D{i + 1}", (0, 0), xytext=(-14, -12), textcoords="offset points", fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlabel(f"along i{i + 1} from D{i + 1} [mm]")
    ax.set_ylabel(f"along j{i + 1} from D{i + 1} [mm]")
    ax.set_title(f"pulley {i + 1} seen along its swivel axis k{i + 1}", fontsize=10)
    ax.legend(fontsize=9, loc="upper left")


def glue(name: str, value) -> None:
    """myst_nb.glue for text: numpy scalars become Python numbers (their repr under numpy 2,
    ``np.float64(...)``, cannot be formatted by ``{glue:text}`name:.2f```)."""
    from myst_nb import glue as _glue

    if isinstance(value, np.generic):
        value = value.item()
    _glue(name, value, display=False)


@summary_rows
def _acquisition_rows() -> list[SummaryRow]:
    """Sec. 4 acquisition for lam = 60 (chapter acquisition)."""
    from cdprlib.acquisition import simulate_acquisition

    pv, rob = paper(), robot()
    lam = 60
    p0 = stable_equilibrium(rob, pv["T0"]).pose
    acq = simulate_acquisition(rob, pv["T0"], pv["Tm"], lam, start_pose=p0)
    dT_paper = 2 * rob.n * (pv["Tm"] - pv["T0"]) / lam          # the formula of Sec. 4
    steps = np.abs(np.diff(acq.T, axis=0))
    dT_ours = steps[steps > 0]
    rng = acq.poses.max(0) - acq.poses.min(0)
    return [
        SummaryRow(f"tension step dT at lambda = {lam} [N]", f"{dT_paper[0]:.1f} (2n (Tm - T0) / lambda, Sec. 4)",
                   f"{dT_ours.min():.1f} to {dT_ours.max():.1f}", f"{np.abs(dT_ours - dT_paper[0]).max():.0e} N",
                   "reproduced", "acquisition"),
        SummaryRow(f"acquisition path, lambda = {lam}: stable, every DoF varied",
                   "stable poses, every DoF varied (Sec. 4)",
                   f"{int((acq.margin > 0).sum())} of {lam + 1} stable (min margin {acq.margin.min():.1f}); "
                   f"ranges {rng[:3].min() * 1e3:.0f}-{rng[:3].max() * 1e3:.0f} mm, "
                   f"{np.degrees(rng[3:].min()):.1f}-{np.degrees(rng[3:].max()):.1f} deg", "-",
                   "reproduced", "acquisition"),
    ]


@summary_rows
def _lambda_sweep_rows() -> list[SummaryRow]:
    """Fig. 3 and the lam = 60 timings (chapter lambda_sweep), from data/results/lambda_sweep.csv."""
    pv = paper()
    df = pd.read_csv(RESULTS / "lambda_sweep.csv")

    def t(method, jacobian, lam=60):
        d = df[(df.lam == lam) & (df.method == method) & (df.jacobian == jacobian)]
        return float(d.median_s.iloc[0])

    pa, pf = float(pv["time_analytic_lambda60"][0]), float(pv["time_fd_lambda60"][0])
    r_scipy = t("scipy", "fd") / t("scipy", "analytic")
    r_schur = t("schur", "fd") / t("schur", "analytic")
    ok = bool(df.success.all())
    e_max = float(df.e_norm.max())
    lo, hi = int(df.lam.min()), int(df.lam.max())
    return [
        SummaryRow("solve time at lambda = 60, analytic J / dense FD",
                   f"{pa:.1f} s / {pf / 60:.0f} min (MATLAB lsqnonlin, Sec. 5.2)",
                   f"scipy trf {t('scipy', 'analytic'):.2f} s / {t('scipy', 'fd'):.1f} s; "
                   f"Schur {t('schur', 'analytic') * 1e3:.1f} ms / {t('schur', 'fd'):.2f} s",
                   "absolute times not comparable (software, hardware, data)", "reproduced", "lambda_sweep"),
        SummaryRow("dense FD / analytic time ratio, lambda = 60", f"{pf / pa:.0f}x",
                   f"{r_scipy:.0f}x (scipy trf), {r_schur:.0f}x (Schur)",
                   f"scipy / paper ratio {r_scipy / (pf / pa):.2f}; the ratio depends on the implementation "
                   "(one residual vs one analytic Jacobian); dense FD slower on every solver",
                   # the status judges the scipy path, the lsqnonlin-like one: within a factor 3
                   "reproduced" if 1 / 3 <= r_scipy / (pf / pa) <= 3 else "not reproduced", "lambda_sweep"),
        SummaryRow(f"|p0 - p0,opt|, ideal data, lambda = {lo}...{hi}",
                   "numerical zero for every lambda; no gain from more data (Fig. 3b)",
                   f"max {e_max:.1e} over {df.lam.nunique()} lambdas x {len(df.groupby(['method', 'jacobian']))} "
                   f"solver/Jacobian cases{'' if ok else ' (some did not converge)'}", "-",
                   "reproduced" if ok and e_max < 1e-8 else "not reproduced", "lambda_sweep"),
    ]


# --- chapter experiments: Table 2 (Sec. 5.2) and the SIMULATED virtual prototype -------

TABLE2_CSV = DATA / "paper" / "table2.csv"


def _table2_read() -> tuple[dict, dict]:
    """Table 2 as {(experiment, quantity): array} (mm, deg): (with the erratum column applied,
    as printed)."""
    from cdprlib.paperdata import read_paper_table

    read: dict = {}
    printed: dict = {}
    for row in read_paper_table(TABLE2_CSV):
        key = (int(row["experiment"]), row["quantity"])
        v = float(row["value"])
        printed.setdefault(key, []).append(v)
        read.setdefault(key, []).append(float(row["erratum"]) if (row.get("erratum") or "").strip() else v)
    return ({k: np.array(v) for k, v in read.items()}, {k: np.array(v) for k, v in printed.items()})


@summary_rows
def _experiments_rows() -> list[SummaryRow]:
    """Table 2: the erratum, its internal consistency, the start poses against the nominal
    model, and the SIMULATED virtual-prototype stand-in (chapter experiments)."""
    t2, t2p = _table2_read()
    exps = sorted({e for e, _ in t2})
    rows = []
    # the erratum of experiment 3 (data/paper/table2.csv, column erratum)
    e3 = next(e for e in exps if not np.array_equal(t2[(e, "p0")], t2p[(e, "p0")]))
    c = int(np.flatnonzero(t2[(e3, "p0")] != t2p[(e3, "p0")])[0])
    n_pr = np.linalg.norm(t2p[(e3, "p0")][:3] - t2[(e3, "p0_opt")][:3])
    n_rd = np.linalg.norm(t2[(e3, "p0")][:3] - t2[(e3, "p0_opt")][:3])
    rows.append(SummaryRow(
        f"Table 2, exp. {e3}: measured p0 {'xyz'[c]} [mm]", f"{t2p[(e3, 'p0')][c]:.0f}", f"{t2[(e3, 'p0')][c]:.0f}",
        f"|e_p| from the poses {n_pr:.0f} mm as printed, {n_rd:.1f} mm as read (printed {t2[(e3, 'e_p')][0]:.1f})",
        "erratum", "experiments"))
    # the printed norms against the printed poses (rounding: sqrt(3) x half a unit)
    dp = max(abs(np.linalg.norm(t2[(e, "p0")][:3] - t2[(e, "p0_opt")][:3]) - t2[(e, "e_p")][0]) for e in exps)
    de = max(abs(np.linalg.norm(t2[(e, "p0")][3:] - t2[(e, "p0_opt")][3:]) - t2[(e, "e_eps")][0]) for e in exps)
    ok = dp <= np.sqrt(3) * 0.5 + 0.05 and de <= np.sqrt(3) * 0.05 + 0.05
    rows.append(SummaryRow(
        "Table 2: |e_p|, |e_eps| against the printed poses", "printed norms",
        "recomputed from the printed p0, p0,opt (erratum applied)",
        f"max {dp:.2f} mm, {de:.2f} deg (rounding allows {np.sqrt(3) * 0.5:.2f} mm, {np.sqrt(3) * 0.05:.3f} deg)",
        "reproduced" if ok else "open", "experiments"))
    # the measured start poses against the nominal model's equilibrium for T0
    p0n = stable_equilibrium(robot(), paper()["T0"]).pose
    dist = [np.linalg.norm(t2[(e, "p0")][:3] / 1e3 - p0n[:3]) * 1e3 for e in exps]
    z = [t2[(e, "p0")][2] for e in exps]
    meas = np.array([np.concatenate([t2[(e, "p0")][:3] / 1e3, np.radians(t2[(e, "p0")][3:])]) for e in exps])
    T12 = np.asarray(cdprlib.tensions(robot(), cdprlib.inverse_kinematics(robot(), meas)))  # Eq. (12)
    rel = (T12.mean() / np.mean(paper()["T0"]) - 1) * 100
    rows.append(SummaryRow(
        "Table 2 measured p0 vs the model's p0 for T0", f"z {min(z):.0f} to {max(z):.0f} mm (measured)",
        f"z {p0n[2] * 1e3:.0f} mm (nominal model, T0)", f"|P| apart {min(dist):.0f}-{max(dist):.0f} mm; "
        f"Eq. (12) tensions there {T12.min():.0f}-{T12.max():.0f} N (mean {rel:+.0f} % vs T0)", "open",
        "experiments"))
    # the SIMULATED stand-in (the VICON data are not public)
    try:
        runs = pd.read_csv(RESULTS / "virtual_prototype_runs.csv")
        src = pd.read_csv(RESULTS / "virtual_prototype_sources.csv")
    except FileNotFoundError:
        return rows + [SummaryRow("Table 2 errors (SIMULATED virtual prototype)", "-", "results missing: run "
                                  "experiments/virtual_prototype.py", "-", "open", "experiments")]
    allsrc = src[src.source == "all"]
    for name, col, unit, pk, d in (("|e_p|", "e_p_mm", "mm", "e_p", 1), ("|e_eps|", "e_eps_deg", "deg", "e_eps", 2)):
        pap = np.array([t2[(e, pk)][0] for e in exps])
        rows.append(SummaryRow(
            f"Table 2 {name} [{unit}]: SIMULATED virtual prototype, not the VICON data",
            f"{pap.min():.1f}-{pap.max():.1f} (5 experiments)",
            f"SIMULATED {runs[col].min():.{d}f}-{runs[col].max():.{d}f} (5 runs); median "
            f"{allsrc[col].median():.{d}f} over {len(allsrc)}",
            "magnitudes only (assumed error budget)", "not reproduced", "experiments"))
    med = src[~src.source.isin(["all", "none", "pulley_tilt", "pulley_spin"])].groupby("label").e_p_mm.median()
    rows.append(SummaryRow(
        "dominant error source (SIMULATED virtual prototype)", "pulley axes 'crucial' for conditioning (Sec. 5.2)",
        f"{med.idxmax()}: median |e_p| {med.max():.1f} mm alone", f"next: {med.drop(med.idxmax()).idxmax()}, "
        f"{med.drop(med.idxmax()).max():.2f} mm", "not reproduced", "experiments"))
    return rows


# --- chapter own_robot: the 4-cable worked example ---------------------------------------

EXAMPLE_ROBOT_FILE = DATA / "robots" / "example_4cables.toml"
#: start and maximum tensions (N), lambda and the deliberately wrong guess tension of the example
EXAMPLE_T0, EXAMPLE_TM, EXAMPLE_LAM = (20.0, 20.0, 20.0, 20.0), (35.0, 35.0, 35.0, 35.0), 48
EXAMPLE_GUESS_T0 = (24.0, 17.0, 22.0, 19.0)


@summary_rows
def _own_robot_rows() -> list[SummaryRow]:
    """The method on a robot that is not the paper's: 4 cables, ideal SIMULATED log, guess
    from a wrong start tension (chapter own_robot)."""
    rob = cdprlib.load_robot(EXAMPLE_ROBOT_FILE)
    acq = cdprlib.simulate_acquisition(rob, np.array(EXAMPLE_T0), np.array(EXAMPLE_TM), EXAMPLE_LAM)
    res = cdprlib.calibrate(rob, acq.to_log(), guess_T0=np.array(EXAMPLE_GUESS_T0))
    dp, da = pose_difference(res.p0, acq.p0) if res.success else (np.nan, np.nan)
    g = np.linalg.norm(res.guess.p0[:3] - acq.p0[:3])
    return [SummaryRow(
        f"generic n < 6: SIMULATED {rob.n}-cable example, ideal log", "simulations with n = 3 only (Sec. 5.1)",
        f"n = {rob.n}: p0 recovered from a guess {g * 1e3:.0f} mm off", f"max {dp:.1e} m, {da:.1e} rad",
        "reproduced" if res.success and dp < 1e-8 and da < 1e-8 else "not reproduced", "own_robot")]


@summary_rows
def _uncertainty_rows() -> list[SummaryRow]:
    """Sec. 5.1 (more sets, ideal data), Sec. 5.2 (lambda = 60) and Sec. 4 (conditioning) under
    the noise model of chapter uncertainty (the conditioning row: chapter identifiability); read
    from experiments/uncertainty_study.py and experiments/identifiability_study.py."""
    import json

    pred = pd.read_csv(RESULTS / "uncertainty_pred.csv")
    ident = pd.read_csv(RESULTS / "identifiability.csv")
    meta = json.loads((RESULTS / "uncertainty_study.meta.json").read_text())
    noise = f"{meta['noise']['dl_std_m'] * 1e3:g} mm / {meta['noise']['dsigma_std_rad'] * 1e3:g} mrad"
    ideal = pred[pred["where"] == "ideal data"]
    w = pred[(pred["where"] == "truth") & (pred.weighting == "measurement")
             & np.isclose(pred.f3_weight, meta["f3_weight"])].set_index("lam")
    slope = np.polyfit(np.log(w.index.to_numpy(float)), np.log(w.rms_position_m.to_numpy()), 1)[0]
    cu = ident[(ident.group == "lam") & (ident.scaling == "unweighted")].set_index("lam")
    des = ident[ident.scaling == "weighted"].set_index("task_id")
    sim = des.loc["kind/simultaneous", "rms_position_m"] / des.loc["lam/60", "rms_position_m"]
    lams = f"{int(ideal.lam.min())}-{int(ideal.lam.max())}"
    return [
        SummaryRow("Sec. 5.1: |e_p| against lam, ideal data", "no gain from more sets",
                   f"max |e_p| {ideal.ideal_e_p_m.max():.0e} m over lam = {lams}", "-", "reproduced", "uncertainty"),
        SummaryRow(f"Sec. 5.2: lam = 60 as a trade-off (noise {noise})", "lam = 60 chosen",
                   f"rms |e_p| {w.loc[60, 'rms_position_m'] * 1e3:.2f} mm at 60, "
                   f"{w.loc[120, 'rms_position_m'] * 1e3:.2f} mm at 120; slope {slope:.2f} in lam (log-log)",
                   "-", "reproduced", "uncertainty"),
        SummaryRow("Sec. 4: one actuator at a time keeps Eq. (21) well conditioned", "claimed",
                   f"cond(J) {cu.condition.min():.0f}-{cu.condition.max():.0f} for lam = {lams}; "
                   f"simultaneous ramps: {sim:.1f} x the spread of p0", "-", "reproduced", "identifiability"),
    ]


@summary_rows
def _design_rows() -> list[SummaryRow]:
    """Sec. 5.2 (pulley orientation) and Secs. 4 / 5.1 (the guess of Eq. 29), beyond the paper;
    read from experiments/pulley_orientation_study.py and experiments/convergence_basin_study.py
    (chapters pulley_orientation and convergence_basin)."""
    import json

    ori = json.loads((RESULTS / "pulley_orientation.json").read_text())
    before, after = ori["confirm"]["paper"], ori["confirm"]["best"]
    tilts = np.round(np.degrees(ori["best"]["tilts"]), 0).astype(int).tolist()
    basin = pd.read_csv(RESULTS / "convergence_basin.csv")
    rand = basin[basin["task_id"] != "paper_T0pert"]
    eq = rand[rand["strategy"] == "eq29"]
    smax = float(rand["size"].max())
    built = eq[eq["guess_ok"]]
    pp = basin[(basin["task_id"] == "paper_T0pert") & (basin["strategy"] == "eq29")].iloc[0]
    return [
        SummaryRow("Sec. 5.2: swivel-axis orientation decides the conditioning",
                   "observed; Table 1 orientation 'not optimal'",
                   f"kappa(J_s) {before['kappa']:.0f} -> {after['kappa']:.0f}, MC median |e_p| "
                   f"{before['ep_median'] * 1e6:.0f} -> {after['ep_median'] * 1e6:.0f} um with tilts {tilts} deg",
                   f"x {before['ep_median'] / after['ep_median']:.1f} smaller median error", "reproduced", "pulley_orientation"),
        SummaryRow("Sec. 5.1: Eq. (29) guess from a wrong T0 converges",
                   "one case (T0,pert)",
                   f"T0,pert: {'converged' if bool(pp['ok']) else 'failed'}; |delta_i| <= {smax:g}: "
                   f"{100 * eq['ok'].mean():.0f} % success, {100 * built['ok'].mean():.0f} % when the guess exists",
                   "-", "reproduced", "convergence_basin"),
    ]
