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
