"""``cdpr ik``, ``cdpr static``, ``cdpr fgs``: the model at one pose, the equilibria, the forward problem.

Each subcommand imports numpy and the library when it runs (``cdpr --help`` needs neither).
"""

from __future__ import annotations

import math
import sys

from .common import FGS_TOL, CLIError, floats, load_robot_arg, print_json

__all__ = ["cmd_fgs", "cmd_ik", "cmd_static"]


def cmd_ik(args) -> int:
    """Inverse kinematics and statics at one pose (Eqs. 1-13): l, sigma, psi, T, F3."""
    import numpy as np

    from ..kinematics import inverse_kinematics
    from ..statics import static_residual, tensions

    robot = load_robot_arg(args)
    pose = floats(args.pose, "--pose", 6)
    kin = inverse_kinematics(robot, pose)
    try:
        T, F3 = tensions(robot, kin), static_residual(robot, kin)
    except np.linalg.LinAlgError as exc:
        raise CLIError(f"pose {pose.tolist()}: the statics of Eq. (12) is singular there (the cable wrenches "
                       f"J_a are dependent: no tensions; {exc})") from None
    out = {
        "l": kin.l.tolist(),
        "sigma": kin.sigma.tolist(),
        "psi": kin.psi.tolist(),
        "tension": T.tolist(),
        "static_residual": F3.tolist(),
    }
    if args.json:
        print_json(out)
    else:
        print(f"robot {robot.name}: pose {pose.tolist()}")
        print(f"{'cable':>5} {'l [m]':>12} {'sigma [rad]':>12} {'psi [rad]':>12} {'T (Eq.12) [N]':>14}")
        for i in range(robot.n):
            print(f"{i + 1:>5} {out['l'][i]:12.6f} {out['sigma'][i]:12.6f} {out['psi'][i]:12.6f} {out['tension'][i]:14.6f}")
        print("F3 (Eq. 13):", " ".join(f"{x:.3e}" for x in out["static_residual"]))
    return 0


def cmd_static(args) -> int:
    """Every equilibrium for assigned tensions (Eq. 9), with its stability."""
    from ..equilibria import check_tensions, static_equilibria

    robot = load_robot_arg(args)
    T = check_tensions(robot, floats(args.tension, "--tension", robot.n))
    print(f"cdpr static: {args.starts} seeded starts (seed {args.seed}) ...", file=sys.stderr)
    eqs = static_equilibria(robot, T, starts=args.starts, seed=args.seed)
    print(f"cdpr static: {len(eqs)} distinct equilibria, {sum(e.stable for e in eqs)} stable", file=sys.stderr)
    if args.json:
        print_json({"solutions": [e.to_json() for e in eqs]})
    else:
        print(f"robot {robot.name}, tensions {T.tolist()} N: {len(eqs)} equilibria")
        hdr = f"{'#':>3} {'x':>8} {'y':>8} {'z':>8} {'phi':>8} {'theta':>8} {'chi':>8} {'stable':>7} {'locked':>7} {'min eig':>10} {'residual':>9}"
        print(hdr)
        for k, e in enumerate(eqs):
            p = e.pose
            print(f"{k + 1:>3} " + " ".join(f"{x:8.4f}" for x in p)
                  + f" {str(e.stable):>7} {str(e.stable_locked):>7} {e.min_eigenvalue:10.3f} {e.residual_max:9.1e}")
    return 0


def cmd_fgs(args) -> int:
    """The forward geometrico-static problem (Eq. 15): the pose from sigma and l; exit 1 when no solution."""
    import numpy as np

    from ..fgs import solve_fgs

    robot = load_robot_arg(args)
    sigma = floats(args.sigma, "--sigma", robot.n)
    length = floats(args.length, "--length", robot.n)
    guess = None if args.guess is None else floats(args.guess, "--guess", 6)
    if not (math.isfinite(args.max_residual) and args.max_residual > 0):
        raise CLIError(f"--max-residual must be a finite number > 0, got {args.max_residual!r}")
    try:
        res = solve_fgs(robot, sigma, length, guess=guess, tol=FGS_TOL)
    except np.linalg.LinAlgError as exc:
        print(f"cdpr: fgs: no solution: the solver met a pose where the statics of Eq. (12) is singular ({exc})",
              file=sys.stderr)
        return 1
    residual = float(np.linalg.norm(res.fun)) if np.isfinite(res.fun).all() else math.inf
    if not bool(res.success) or not residual <= args.max_residual:
        why = res.message if not bool(res.success) else "the solver stopped at a nonzero residual"
        print(f"cdpr: fgs: no solution: {why}: residual |F| = {residual:.3g} > {args.max_residual:g} "
              "(inconsistent sigma and l, or a local minimum: try --guess)", file=sys.stderr)
        return 1
    out = {"pose": res.pose.tolist(), "residual_norm": residual, "tension": res.tension.tolist()}
    if args.json:
        print_json(out)
    else:
        print("pose [x y z phi theta chi]:", " ".join(f"{x:.6f}" for x in out["pose"]))
        print(f"residual |F|: {out['residual_norm']:.3e}")
        print("tension (Eq. 12) [N]:", " ".join(f"{x:.4f}" for x in out["tension"]))
    return 0
