"""The ``cdpr`` command: a thin layer over the library that formats JSON or tables.

JSON goes to stdout, messages to stderr. Bad input (a robot file that does not validate,
a pose where a cable cannot be modelled, wrong counts of values) prints one line
``cdpr: error: ...`` and exits with status 2, without a traceback. SI units, radians.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

__all__ = ["main", "build_parser"]


class CLIError(Exception):
    """An error to report in one line, exit status 2."""


def _floats(values, name: str, count: int | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if count is not None and arr.shape != (count,):
        raise CLIError(f"{name} takes {count} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise CLIError(f"{name} must be finite numbers, got {list(values)}")
    return arr


def _dump(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def _robot(args):
    from .robot import load_robot

    return load_robot(args.robot)


def cmd_ik(args) -> int:
    from .kinematics import inverse_kinematics
    from .statics import static_residual, tensions

    robot = _robot(args)
    pose = _floats(args.pose, "--pose", 6)
    kin = inverse_kinematics(robot, pose)
    out = {
        "l": kin.l.tolist(),
        "sigma": kin.sigma.tolist(),
        "psi": kin.psi.tolist(),
        "tension": tensions(robot, kin).tolist(),
        "static_residual": static_residual(robot, kin).tolist(),
    }
    if args.json:
        _dump(out)
    else:
        print(f"robot {robot.name}: pose {pose.tolist()}")
        print(f"{'cable':>5} {'l [m]':>12} {'sigma [rad]':>12} {'psi [rad]':>12} {'T (Eq.12) [N]':>14}")
        for i in range(robot.n):
            print(f"{i + 1:>5} {out['l'][i]:12.6f} {out['sigma'][i]:12.6f} {out['psi'][i]:12.6f} {out['tension'][i]:14.6f}")
        print("F3 (Eq. 13):", " ".join(f"{x:.3e}" for x in out["static_residual"]))
    return 0


def cmd_static(args) -> int:
    from .equilibria import check_tensions, static_equilibria

    robot = _robot(args)
    T = check_tensions(robot, _floats(args.tension, "--tension", robot.n))
    if args.starts < 0:
        raise CLIError("--starts must be >= 0")
    print(f"cdpr static: {args.starts} seeded starts (seed {args.seed}) ...", file=sys.stderr)
    eqs = static_equilibria(robot, T, starts=args.starts, seed=args.seed)
    print(f"cdpr static: {len(eqs)} distinct equilibria, {sum(e.stable for e in eqs)} stable", file=sys.stderr)
    if args.json:
        _dump({"solutions": [e.to_json() for e in eqs]})
    else:
        print(f"robot {robot.name}, tensions {T.tolist()} N: {len(eqs)} equilibria")
        hdr = f"{'#':>3} {'x':>8} {'y':>8} {'z':>8} {'phi':>8} {'theta':>8} {'chi':>8} {'stable':>7} {'locked':>7} {'min eig':>10} {'residual':>9}"
        print(hdr)
        for k, e in enumerate(eqs):
            p = e.pose
            print(f"{k + 1:>3} " + " ".join(f"{x:8.4f}" for x in p)
                  + f" {str(e.stable):>7} {str(e.stable_locked):>7} {e.min_eigenvalue:10.3f} {e.residual:9.1e}")
    return 0


def cmd_fgs(args) -> int:
    from .fgs import solve_fgs

    robot = _robot(args)
    sigma = _floats(args.sigma, "--sigma", robot.n)
    length = _floats(args.length, "--length", robot.n)
    guess = None if args.guess is None else _floats(args.guess, "--guess", 6)
    res = solve_fgs(robot, sigma, length, guess=guess)
    if not bool(res.success):
        raise CLIError(f"the forward geometrico-static problem did not converge: {res.message}")
    out = {"pose": res.pose.tolist(), "residual": float(res.residual), "tension": res.tension.tolist()}
    if args.json:
        _dump(out)
    else:
        print("pose [x y z phi theta chi]:", " ".join(f"{x:.6f}" for x in out["pose"]))
        print(f"residual |F|: {out['residual']:.3e}")
        print("tension (Eq. 12) [N]:", " ".join(f"{x:.4f}" for x in out["tension"]))
    return 0


def cmd_derive(args) -> int:
    try:
        from .symbolic import check as symcheck
    except ImportError as exc:  # pragma: no cover - the subpackage ships with cdprlib
        raise CLIError(f"the symbolic module is not available: {exc}") from exc
    status = 0
    if args.latex:
        symcheck.write_latex(args.latex)
        print(f"cdpr derive: LaTeX written to {args.latex}", file=sys.stderr)
    if args.check or not args.latex:
        status = symcheck.main_check(["--fast"] if args.fast else [])
    return int(status)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cdpr",
        description="Suspended under-actuated CDPR model and self-calibration (Idà, Merlet, Carricato, CableCon 2019).",
    )
    sub = p.add_subparsers(dest="command", required=True)

    ik = sub.add_parser("ik", help="inverse kinematics and statics at one pose (Eqs. 1-13)")
    ik.add_argument("--robot", required=True, help="robot file (TOML)")
    ik.add_argument("--pose", required=True, nargs=6, type=float, metavar=("X", "Y", "Z", "PHI", "THETA", "CHI"))
    ik.add_argument("--json", action="store_true", help="print JSON")
    ik.set_defaults(func=cmd_ik)

    st = sub.add_parser("static", help="all equilibria for assigned tensions (Eq. 9), with stability")
    st.add_argument("--robot", required=True)
    st.add_argument("--tension", required=True, nargs="+", type=float, metavar="T")
    st.add_argument("--starts", type=int, default=400, help="number of seeded random starts (default 400)")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument("--json", action="store_true")
    st.set_defaults(func=cmd_static)

    fg = sub.add_parser("fgs", help="forward geometrico-static problem (Eq. 15): pose from sigma and l")
    fg.add_argument("--robot", required=True)
    fg.add_argument("--sigma", required=True, nargs="+", type=float)
    fg.add_argument("--length", required=True, nargs="+", type=float)
    fg.add_argument("--guess", nargs=6, type=float, metavar=("X", "Y", "Z", "PHI", "THETA", "CHI"))
    fg.add_argument("--json", action="store_true")
    fg.set_defaults(func=cmd_fgs)

    dv = sub.add_parser("derive", help="symbolic derivation and check of Eqs. (23)-(28)")
    dv.add_argument("--check", action="store_true", help="verify the paper's closed forms (default)")
    dv.add_argument("--fast", action="store_true", help="the quick subset of the check")
    dv.add_argument("--latex", metavar="DIR", help="write the derived forms as LaTeX into DIR")
    dv.set_defaults(func=cmd_derive)
    return p


def main(argv=None) -> int:
    from .kinematics import KinematicsError
    from .robot import RobotFileError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (CLIError, RobotFileError, KinematicsError, ValueError, OSError) as exc:
        print(f"cdpr: error: {exc}", file=sys.stderr)
        return 2
    except np.linalg.LinAlgError as exc:
        print(f"cdpr: error: singular configuration ({exc})", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
