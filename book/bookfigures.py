"""The book's figures of the robot: the robot at a pose in 3D, a pulley in 2D, frames and axes.

Chapters import this module next to ``bookhelpers``. Everything here draws on matplotlib
axes what the library computes: the kinematics of the pose (``cdprlib.inverse_kinematics``)
and the points of the pulleys and of the wrapped cables (``cdprlib.pulleys.pulley_geometry``).

* :func:`draw_robot`: cables, pulleys and their frames, platform triangle, P, G, base axes;
* :func:`draw_pulley_plane`, :func:`draw_pulley_top`: one pulley in its swivel plane, and
  seen along its swivel axis;
* :func:`draw_frame`, :func:`set_equal_3d`, :func:`label_axes_3d`: 3D axes helpers;
  :data:`CABLE_COLORS`: one colour per cable, shared by every chapter's plots.
"""

from __future__ import annotations

import numpy as np

import cdprlib
from cdprlib.pulleys import pulley_geometry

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
    """x, y, z axis labels with the unit."""
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_zlabel(f"z [{unit}]")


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
