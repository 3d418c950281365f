"""The ``cdpr`` command: a thin layer over the library that formats JSON or tables.

JSON goes to stdout, messages to stderr. Bad input (a robot file that does not validate,
a pose where a cable cannot be modelled, wrong counts of values) prints one line
``cdpr: error: ...`` and exits with status 2, without a traceback. SI units, radians.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time

import numpy as np

__all__ = ["main", "build_parser", "print_json"]


class CLIError(Exception):
    """An error to report in one line, exit status 2."""


def _floats(values, name: str, count: int | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if count is not None and arr.shape != (count,):
        raise CLIError(f"{name} takes {count} values, got {arr.size}")
    if not np.isfinite(arr).all():
        raise CLIError(f"{name} must be finite numbers, got {list(values)}")
    return arr


def _non_finite(obj, path: str = ""):
    """(path, value) of the first NaN or infinity in a JSON-like object, or None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (path, obj)
    if isinstance(obj, dict):
        items = ((f"{path}.{k}" if path else str(k), v) for k, v in obj.items())
    elif isinstance(obj, (list, tuple)):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(obj))
    else:
        return None
    for where, value in items:
        found = _non_finite(value, where)
        if found is not None:
            return found
    return None


def print_json(obj) -> None:
    """Print ``obj`` as one JSON document, or nothing: a NaN or infinity is an error naming the field."""
    bad = _non_finite(obj)
    if bad is not None:
        raise CLIError(f"the result is not finite, nothing printed: {bad[0]} = {bad[1]!r}")
    text = json.dumps(obj, indent=2, allow_nan=False)  # the whole document before any of it
    sys.stdout.write(text + "\n")


def _robot(args):
    from .robot import load_robot

    return load_robot(args.robot)


def cmd_ik(args) -> int:
    from .kinematics import inverse_kinematics
    from .statics import static_residual, tensions

    robot = _robot(args)
    pose = _floats(args.pose, "--pose", 6)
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
    from .equilibria import check_tensions, static_equilibria

    robot = _robot(args)
    T = check_tensions(robot, _floats(args.tension, "--tension", robot.n))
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
    from .fgs import solve_fgs

    robot = _robot(args)
    sigma = _floats(args.sigma, "--sigma", robot.n)
    length = _floats(args.length, "--length", robot.n)
    guess = None if args.guess is None else _floats(args.guess, "--guess", 6)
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


def cmd_derive(args) -> int:
    try:
        from .symbolic import check as symcheck
    except ImportError as exc:  # pragma: no cover - the subpackage ships with cdprlib
        raise CLIError(f"the symbolic module is not available: {exc}") from exc
    if not args.latex:
        return int(symcheck.main_check(["--fast"] if args.fast else []))
    results = None
    if args.check:
        t0 = time.perf_counter()
        results = symcheck.run_check(fast=args.fast)
        print(symcheck.format_results(results))
        ok = all(r.verified for r in results)
        print(f"{'all verified' if ok else 'FAILED'} in {time.perf_counter() - t0:.1f} s")
    symcheck.write_latex(args.latex, results=results)
    print(f"cdpr derive: LaTeX written to {args.latex}", file=sys.stderr)
    return 0 if results is None or all(r.verified for r in results) else 1


def cmd_simulate(args) -> int:
    """Simulate the acquisition of Sec. 4 and write the measurement log (and the truth)."""
    from .acquisition import simulate_acquisition
    from .noise import MeasurementModel
    from .io.logs import write_log

    robot = _robot(args)
    T0 = _floats(args.T0, "--T0", robot.n)
    Tm = _floats(args.Tm, "--Tm", robot.n)
    start = None if args.start_pose is None else _floats(args.start_pose, "--start-pose", 6)
    model = MeasurementModel(
        quantize=args.quantize, swivel_bits=args.swivel_bits, motor_bits=args.motor_bits,
        drum_radius=args.drum_radius, dl_std=args.dl_std, dsigma_std=args.dsigma_std,
        tension_std=args.tension_std, acc_std=args.acc_std,
    )
    print(f"cdpr simulate: lambda = {args.lam}, T0 = {T0.tolist()} N, Tm = {Tm.tolist()} N"
          + ("" if model.ideal else f", measurement model {model.to_json()} (seed {args.seed})"), file=sys.stderr)
    acq = simulate_acquisition(robot, T0, Tm, args.lam, model=model, seed=args.seed, start_pose=start,
                               starts=args.starts,
                               progress=sys.stderr.isatty() if args.progress is None else args.progress)
    if args.sensors is None:
        log = acq.to_log(source=args.out)
    else:
        from .acquisition import sensor_log

        log = sensor_log(acq, robot, sensors=args.sensors, seed=args.seed, source=args.out)
    write_log(log, args.out)
    print(f"cdpr simulate: start pose {np.round(acq.p0, 6).tolist()}, smallest stability margin "
          f"{acq.margin.min():.4g}; log written to {args.out}", file=sys.stderr)
    if args.truth:
        truth = acq.truth()
        bad = _non_finite(truth)
        if bad is not None:
            raise CLIError(f"the truth is not finite, {args.truth} not written: {bad[0]} = {bad[1]!r}")
        text = json.dumps(truth, indent=2, allow_nan=False) + "\n"  # the whole document, then the file
        with open(args.truth, "w", encoding="utf-8") as fh:
            fh.write(text)
        print(f"cdpr simulate: truth written to {args.truth}", file=sys.stderr)
    return 0


def cmd_calibrate(args) -> int:
    """Calibrate the start pose from a measurement log (Eqs. 21, 15, 29).

    Exit status 0 on success; 1 when the solver did not converge (the JSON then has
    success false, the reason in message, and null answers); 2 on bad input.
    """
    import warnings

    from .calibration import EQ29_STARTS, SEARCH_STARTS, calibrate, initial_guess
    from .io.logs import read_log, with_start_as_set

    robot = _robot(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(args.log, robot=robot)
    for w in caught:
        print(f"cdpr: notice: {w.message}", file=sys.stderr)
    if args.start_as_set:
        log = with_start_as_set(log)
        print("cdpr calibrate: the start (k = 0) is also measurement set k = 1 of the fit; the log's sets "
              f"k = 1..{log.lam - 1} are k = 2..{log.lam} in the output", file=sys.stderr)
    guess_T0 = None if args.guess_T0 is None else _floats(args.guess_T0, "--guess-T0", robot.n)
    start = None if args.start_pose is None else _floats(args.start_pose, "--start-pose", 6)
    mode = args.guess if args.guess is not None else ("pose" if start is not None and not log.in_newtons else "eq29")
    if mode == "eq29":
        how = "initial guess (Eq. 29) by continuation" + (
            f" from guess T0 = {guess_T0.tolist()} N" if guess_T0 is not None else " over the log's set-points")
    elif mode == "search":
        how = (f"initial guess by a search over {args.starts if args.starts is not None else SEARCH_STARTS} start "
               f"poses (seed {args.seed}; no tension used)")
    else:
        how = "initial guess from the start pose (no tension used)"
    print(f"cdpr calibrate: {args.log}: n = {log.n}, lambda = {log.lam}; {how}", file=sys.stderr)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    if (args.sigma_length is None) != (args.sigma_swivel is None):
        raise CLIError("--sigma-length and --sigma-swivel go together: declare the noise of both sensors")
    sigmas = {"--sigma-length": args.sigma_length, "--sigma-swivel": args.sigma_swivel,
              "--sigma-acc": args.sigma_acc, "--sigma-tension": args.sigma_tension}
    for name, v in sigmas.items():
        if v is not None and not (math.isfinite(v) and v > 0):
            raise CLIError(f"{name} must be a finite number > 0, got {v}")
    noise = None
    if any(v is not None for v in sigmas.values()):
        from .noise import MeasurementModel

        noise = MeasurementModel(dl_std=args.sigma_length or 0.0, dsigma_std=args.sigma_swivel or 0.0,
                                 acc_std=args.sigma_acc or 0.0, tension_std=args.sigma_tension or 0.0)
    if not (math.isfinite(args.loss_scale) and args.loss_scale > 0):
        raise CLIError(f"--loss-scale must be a finite number > 0, got {args.loss_scale}")
    t = time.perf_counter()
    guess = mode
    if mode == "eq29":  # built here, as before the tension-free guesses existed (errors before any solve)
        guess = initial_guess(robot, log, guess_T0=guess_T0, start_pose=start,
                              starts=EQ29_STARTS if args.starts is None else args.starts, seed=args.seed,
                              progress=progress)
    res = calibrate(robot, log, guess=guess, guess_T0=None if mode == "eq29" else guess_T0, start_pose=start,
                    starts=args.starts, seed=args.seed, jacobian=args.jacobian, method=args.method, noise=noise,
                    loss=args.loss, f_scale=args.loss_scale, progress=progress, sensors=args.sensors,
                    estimate=args.estimate or ())
    if res.precheck is not None:
        _print_identifiability(res.precheck)
    guess_s = res.timings.get("guess_s", 0.0) if mode != "eq29" else time.perf_counter() - t - res.time_s
    print(f"cdpr calibrate: guess {max(guess_s, 0.0) * 1e3:.1f} ms; Eq. (21) solved ({args.method}, "
          f"{args.jacobian} Jacobian)", file=sys.stderr)
    out = res.to_json()
    verdict = "converged" if res.success else ("NOT IDENTIFIABLE" if res.identifiable is False else "NOT CONVERGED")
    print(f"cdpr calibrate: {verdict}: cost {res.cost:.3e}, "
          f"{res.nfev} residual / {res.njev} Jacobian evaluations, {res.time_s * 1e3:.1f} ms: {res.message}",
          file=sys.stderr)
    if args.json:
        print_json(out)
    elif res.success:
        print(f"robot {robot.name}, log {args.log}: lambda = {log.lam}")
        print("p0 [x y z phi theta chi]:", " ".join(f"{x:.6f}" for x in res.p0))
        print("sigma0 [rad]:", " ".join(f"{x:.6f}" for x in res.sigma0))
        print("l0 [m]:", " ".join(f"{x:.6f}" for x in res.l0))
        for g, v in res.parameters.items():
            std = " ".join(f"{x:.2e}" for x in res.parameters_std[g])
            print(f"{g}:", " ".join(f"{x:.8g}" for x in v), f"(std {std})")
        if res.evidence is None:
            print(f"sensors {', '.join(res.sensors)}; condition number {res.condition_number:.3g}; "
                  f"cost {res.cost:.3e}, nfev {res.nfev}, njev {res.njev}, time {res.time_s * 1e3:.2f} ms")
            return 0
        print("p0 std [m, rad] (" + str(res.uncertainty_source) + "):", " ".join(f"{x:.2e}" for x in res.p0_std))
        print("sigma0 std [rad]:", " ".join(f"{x:.2e}" for x in res.sigma0_std) + "; l0 std [m]:",
              " ".join(f"{x:.2e}" for x in res.l0_std))
        rms = res.residual_rms
        labels = (("length_m", "lengths", " m"), ("swivel_rad", "swivel angles", " rad"),
                  ("equilibrium", "equilibrium", ""), ("accelerometer_ms2", "accelerometer", " m/s^2"),
                  ("tension_n", "tensions", " N"))
        text = ", ".join(f"{label} {rms[key]:.2e}{unit}" for key, label, unit in labels if key in rms)
        print(f"residual RMS: {text}; condition number {res.condition_number:.3g}; "
              f"consistent {res.consistent}; admissible {res.admissible} (min tension {res.min_tension:.3g} N)")
        if res.outliers:
            print("outlier sets k:", " ".join(map(str, res.outliers)))
        print(f"cost {res.cost:.3e}, nfev {res.nfev}, njev {res.njev}, time {res.time_s * 1e3:.2f} ms")
    else:
        print(f"{verdict.lower()}: {res.message}")
    return 0 if res.success else 1


def _print_identifiability(rep) -> None:
    """The pre-check of a calibration with other sensors or estimated groups, on stderr."""
    std = "; ".join(f"{k} " + " ".join(f"{x:.2e}" for x in v) for k, v in rep.std.items())
    print(f"cdpr calibrate: identifiable at the guess with {', '.join(rep.sensors)}"
          + (f", estimating {', '.join(rep.estimate)}" if rep.estimate else "")
          + f": {rep.count['equations']} equations for {rep.count['unknowns']} unknowns, smallest scaled singular "
            f"value {rep.smallest:.2e}, condition number {rep.condition_number:.3g}; predicted std "
            f"({rep.noise_source}): {std}", file=sys.stderr)


def _print_report(report, args, out_path: str) -> None:
    """The report of an import: its lines on stdout, or with --json one JSON document (plus ``"out"``)."""
    if args.json:
        print_json({**report.to_dict(), "out": out_path})
    else:
        print("\n".join(report.lines()))


def cmd_import_robot(args) -> int:
    """Convert another program's robot description into a robot file (TOML)."""
    from .io.irma import read_irma_robot
    from .robot import save_robot

    robot, report = read_irma_robot(args.config)  # --format irma-json: the only choice
    save_robot(robot, args.out)
    print(f"cdpr import-robot: {robot.n} cables; robot file written to {args.out}", file=sys.stderr)
    _print_report(report, args, args.out)
    return 0


def cmd_import_log(args) -> int:
    """Convert a controller's log into a measurement log (CSV)."""
    from .io.irma import read_irma_log
    from .io.logs import write_log

    robot = _robot(args)
    log, report = read_irma_log(args.log, robot, drives=args.drives, config=args.config,  # --format irma-log
                                first_equilibrium=args.first_equilibrium)
    write_log(log, args.out)
    print(f"cdpr import-log: n = {log.n}, lambda = {log.lam} (first equilibrium: {report.first_equilibrium}), "
          f"T in {log.tension_unit}; measurement log written to {args.out}", file=sys.stderr)
    _print_report(report, args, args.out)
    return 0


#: What argparse itself reads as a negative number (its own pattern); other negative numbers
#: (-1.2e-05, -inf, -nan, -1.) it takes for options.
_ARGPARSE_NEGATIVE = re.compile(r"^-\d+$|^-\d*\.\d+$")
#: Options whose value is a file or folder name, never a number.
_PATH_OPTIONS = frozenset({"--robot", "--log", "--out", "--truth", "--latex", "--config"})

#: Bounds of the counts, stated in the help and the README: the multi-start size (the
#: paper's case takes 0.5 s for 400 starts, about 2 min for the largest) and lambda of
#: ``simulate`` (one row per set in the log: ~100 MB at the largest).
MAX_STARTS = 100_000
MAX_LAMBDA = 1_000_000
#: The forward problem (Eq. 15): the solver's residual tolerance (max |F|), and the largest
#: |F| (2-norm) accepted as a solution, its square root: data consistent to about six digits.
FGS_TOL = 1e-12
FGS_MAX_RESIDUAL = math.sqrt(FGS_TOL)


def _positional_negatives(argv: list[str]) -> list[str]:
    """Make every negative number a value: ``-1.2e-05``, ``-inf`` become `` -1.2e-05``, `` -inf``.

    argparse takes a token that starts with '-' and is not a plain decimal for an option
    and stops reading the values of --pose, --sigma, ... there. With a leading space it
    is a value, and ``float``/``int`` read it as the same number (they ignore spaces).
    """
    out = []
    for i, a in enumerate(argv):
        prev = argv[i - 1] if i else ""
        if a.startswith("-") and not a.startswith("--") and not _ARGPARSE_NEGATIVE.match(a) \
                and prev not in _PATH_OPTIONS and _is_float(a):
            a = " " + a
        out.append(a)
    return out


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _int_in(name: str, lo: int, hi: int | None = None, what: str = "an integer in"):
    """An argparse type: an integer in lo..hi, else an error that names the option and the range."""
    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text.strip()!r}") from None
        if value < lo or (hi is not None and value > hi):
            rng = f"{lo}..{hi}" if hi is not None else ""
            raise argparse.ArgumentTypeError(f"must be {what}{' ' + rng if rng else ''}, got {value}")
        return value

    parse.__name__ = name  # argparse names the type in some messages
    return parse


_STARTS = _int_in("starts", 0, MAX_STARTS)


def _search_starts() -> int:
    from .calibration.search import SEARCH_STARTS

    return SEARCH_STARTS
_SEED = _int_in("seed", 0, what="a non-negative integer")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``cdpr`` command: one subcommand per task (see ``cdpr -h``)."""
    from .io.irma import FIRST_EQUILIBRIUM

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
    st.add_argument("--starts", type=_STARTS, default=400,
                    help=f"number of seeded random starts, 0..{MAX_STARTS} (default 400)")
    st.add_argument("--seed", type=_SEED, default=0, help="seed of the starts, a non-negative integer (default 0)")
    st.add_argument("--json", action="store_true")
    st.set_defaults(func=cmd_static)

    fg = sub.add_parser(
        "fgs", help="forward geometrico-static problem (Eq. 15): pose from sigma and l",
        description="Forward geometrico-static problem (Eq. 15): the pose from swivel angles and cable lengths. "
                    f"The solver's tolerance is max |F| <= {FGS_TOL:g}; a pose is an answer only when it "
                    f"converged with |F| <= --max-residual (default {FGS_MAX_RESIDUAL:g}, the square root of "
                    "that tolerance: sigma and l consistent to about six digits). Exit status: 0 solved; 1 no "
                    "solution (the residual in the message, nothing on stdout); 2 bad input.")
    fg.add_argument("--robot", required=True)
    fg.add_argument("--sigma", required=True, nargs="+", type=float)
    fg.add_argument("--length", required=True, nargs="+", type=float)
    fg.add_argument("--guess", nargs=6, type=float, metavar=("X", "Y", "Z", "PHI", "THETA", "CHI"))
    fg.add_argument("--max-residual", type=float, default=FGS_MAX_RESIDUAL, metavar="F",
                    help=f"largest |F| (2-norm of Eq. 15: rad, m, N, N m) accepted (default {FGS_MAX_RESIDUAL:g})")
    fg.add_argument("--json", action="store_true")
    fg.set_defaults(func=cmd_fgs)

    dv = sub.add_parser("derive", help="symbolic derivation and check of Eqs. (23)-(28)")
    dv.add_argument("--check", action="store_true", help="verify the paper's closed forms (default)")
    dv.add_argument("--fast", action="store_true", help="the quick subset of the check")
    dv.add_argument("--latex", metavar="DIR", help="write the derived forms as LaTeX into DIR")
    dv.set_defaults(func=cmd_derive)

    sm = sub.add_parser("simulate", help="simulate the acquisition of Sec. 4 and write a measurement log (CSV)")
    sm.add_argument("--robot", required=True, help="robot file (TOML)")
    sm.add_argument("--T0", required=True, nargs="+", type=float, metavar="T", help="start tensions, N")
    sm.add_argument("--Tm", required=True, nargs="+", type=float, metavar="T", help="maximum tensions, N")
    sm.add_argument("--lambda", dest="lam", required=True, type=_int_in("lambda", 1, MAX_LAMBDA), metavar="L",
                    help=f"number of measurement sets, a multiple of 2n, at most {MAX_LAMBDA}")
    sm.add_argument("--seed", type=_SEED, default=0, help="seed of the measurement errors (default 0)")
    sm.add_argument("--start-pose", nargs=6, type=float, metavar=("X", "Y", "Z", "PHI", "THETA", "CHI"),
                    help="picks the start equilibrium when T0 has several stable ones")
    sm.add_argument("--starts", type=_STARTS, default=400,
                    help=f"multi-start size for the start equilibrium, 0..{MAX_STARTS} (default 400)")
    sm.add_argument("--dl-std", type=float, default=0.0, metavar="M", help="Gaussian error on each dl, m")
    sm.add_argument("--dsigma-std", type=float, default=0.0, metavar="RAD", help="Gaussian error on each dsigma, rad")
    sm.add_argument("--tension-std", type=float, default=0.0, metavar="N", help="error on each tension set-point, N")
    sm.add_argument("--acc-std", type=float, default=0.0, metavar="M/S2",
                    help="Gaussian error on each accelerometer component, m/s^2 (with --sensors accelerometer)")
    sm.add_argument("--sensors", metavar="LIST",
                    help="the sensors the log records, comma-separated: swivel, length, accelerometer (default "
                         "swivel,length; accelerometer adds acc_x, acc_y, acc_z)")
    sm.add_argument("--quantize", action="store_true", help="quantize dl and dsigma by the encoder resolutions")
    sm.add_argument("--swivel-bits", type=int, default=16, help="swivel encoder bits per turn (default 16)")
    sm.add_argument("--motor-bits", type=int, default=20, help="motor encoder bits per turn (default 20)")
    sm.add_argument("--drum-radius", type=float, metavar="M", help="winch drum radius, m (needed by --quantize)")
    sm.add_argument("--out", required=True, metavar="LOG.csv", help="the measurement log to write")
    sm.add_argument("--truth", metavar="TRUTH.json", help="also write the truth (p0, sigma0, l0, poses) as JSON")
    sm.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="a progress bar of the continuation over the set-points on stderr "
                         "(default: when stderr is a terminal)")
    sm.set_defaults(func=cmd_simulate)

    ca = sub.add_parser(
        "calibrate", help="calibrate the start pose from a measurement log (Eqs. 21, 15, 29)",
        description="Calibrate the start pose from a measurement log (Eqs. 21, 15, 29). Exit status: 0 "
                    "converged and identifiable; 1 not converged or not identifiable (the JSON then has success "
                    "false, the reason in message, and null answers); 2 bad input. The JSON carries the evidence: "
                    "identifiable, condition_number, p0_std, l0_std, sigma0_std, residual_rms, outliers, "
                    "consistent, admissible, min_tension; guess (eq29, pose, search) and, for a tension-free guess, "
                    "search (starts, converged, reached_best, tolerance, minima, best_cost, next_best_cost, "
                    "next_best_p0_distance, next_best_p0_angle, skipped_inadmissible, admissible, seed). time_s is "
                    "the solve alone (the guess is not timed).")
    ca.add_argument("--robot", required=True, help="robot file (TOML)")
    ca.add_argument("--log", required=True, metavar="LOG.csv", help="measurement log")
    ca.add_argument("--guess", choices=("eq29", "search", "pose"), default=None,
                    help="the initial guess: eq29, the equilibria of the set-points by continuation (Eq. 29; needs "
                         "the log's T columns in newtons); search, a seeded multi-start over start poses that uses "
                         "no tension (--starts, --seed; --start-pose adds one start); pose, the same from "
                         "--start-pose alone. Default: eq29, or pose for a log not in newtons given --start-pose")
    ca.add_argument("--guess-T0", nargs="+", type=float, metavar="T",
                    help="assumed start tension for the guess of Eq. (29): the set-points are rebuilt by Sec. 4 "
                         "from it")
    ca.add_argument("--start-pose", nargs=6, type=float, metavar=("X", "Y", "Z", "PHI", "THETA", "CHI"),
                    help="with eq29: the guess's start equilibrium is the one reached from it (one static solve, "
                         "its stability checked, no multi-start): the start pose computed once beforehand "
                         "(cdpr static --tension T0), or the pick when several are stable; with pose (or a log not "
                         "in newtons): the start of the tension-free guess; with search: one more start")
    ca.add_argument("--starts", type=_STARTS, default=None,
                    help=f"eq29: multi-start size for the guess's start equilibrium (default 400); search: the "
                         f"number of start poses (default {_search_starts()}); 0..{MAX_STARTS}")
    ca.add_argument("--start-as-set", action="store_true",
                    help="put the start equilibrium into the fit of Eq. (21) as a measured set too (its increments "
                         "are zero), instead of using it only in Eq. (15) for p0; the log's sets k = 1..lam are then "
                         "numbered k = 2..lam + 1 in the output (this is how the IRMA lab's homing code treats a "
                         "run; a log from 'cdpr import-log' holds its start as a set already, unless imported "
                         "with --first-equilibrium start)")
    ca.add_argument("--seed", type=_SEED, default=0,
                    help="seed of those starts, a non-negative integer (default 0)")
    ca.add_argument("--jacobian", choices=("analytic", "fd", "fd-sparse"), default="analytic")
    ca.add_argument("--method", choices=("schur", "scipy"), default="schur",
                    help="schur: the arrow-structured solver (default); scipy: least_squares (reference)")
    ca.add_argument("--sigma-length", type=float, metavar="M",
                    help="declared noise (std) of each cable-length increment, m: weights the fit, standardizes "
                         "the residuals and gives the uncertainty (with --sigma-swivel)")
    ca.add_argument("--sigma-swivel", type=float, metavar="RAD",
                    help="declared noise (std) of each swivel-angle increment, rad (with --sigma-length)")
    ca.add_argument("--sigma-acc", type=float, metavar="M/S2",
                    help="declared noise (std) of each accelerometer component, m/s^2")
    ca.add_argument("--sigma-tension", type=float, metavar="N",
                    help="declared noise (std) of each measured tension (sensor 'tension'), N")
    ca.add_argument("--sensors", metavar="LIST",
                    help="the measurement blocks, comma-separated: swivel, length, accelerometer, tension (the "
                         "equilibrium condition always); default: what the log holds (swivel,length when both)")
    ca.add_argument("--estimate", metavar="LIST",
                    help="parameter groups estimated with the start pose, comma-separated: winch-scale (one factor "
                         "per winch), swivel-axis (two tilt angles per pulley); checked for identifiability first")
    ca.add_argument("--loss", choices=("linear", "soft_l1", "huber", "cauchy"), default="linear",
                    help="robust loss, as scipy names them (default linear: least squares)")
    ca.add_argument("--loss-scale", type=float, default=3.0, metavar="K",
                    help="the robust loss's scale, in standard deviations of the (declared or default) noise")
    ca.add_argument("--json", action="store_true", help="print JSON on stdout")
    ca.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bars on stderr of the guess's continuation over the set-points and of the "
                         "solver's iterations (default: when stderr is a terminal)")
    ca.set_defaults(func=cmd_calibrate)

    ir = sub.add_parser(
        "import-robot", help="convert another program's robot description into a robot file (TOML)",
        description="Convert another program's robot description into a robot file (TOML). --format irma-json: "
                    "the IRMA lab's JSON configuration (active actuators in their order, pulley frames made "
                    "orthonormal, gravity from grav_ax); prints what was found and every key not used "
                    "(cdprlib.io.irma). Exit status 0, or 2 on bad input (file, line and key named).")
    ir.add_argument("--format", required=True, choices=("irma-json",), help="the input's format")
    ir.add_argument("config", metavar="CONFIG.json", help="the robot description to convert")
    ir.add_argument("--out", required=True, metavar="ROBOT.toml", help="the robot file to write")
    ir.add_argument("--json", action="store_true", help="print the report as JSON")
    ir.set_defaults(func=cmd_import_robot)

    il = sub.add_parser(
        "import-log", help="convert a controller's log into a measurement log (CSV)",
        description="Convert a controller's log into a measurement log (CSV). --format irma-log: the IRMA lab's "
                    "controller log (11 fields per line, one line per drive per equilibrium); the T columns are "
                    "the motor torques as logged ('# tension_unit: permille_rated_torque'), dl and dsigma are "
                    "relative to the first logged equilibrium. By default every logged equilibrium is a measured "
                    "set (rows 1..m, row 0 the start = row 1, as the lab's homing code fits them; "
                    "--first-equilibrium start: the first is the start only, rows 1..m-1 the sets). Prints the "
                    "checks (drives, speeds, modes, near-duplicate equilibria, and with --config the "
                    "transmission ratios; cdprlib.io.irma). Exit status 0, or 2 on bad input (file, line and field "
                    "named).")
    il.add_argument("--format", required=True, choices=("irma-log",), help="the input's format")
    il.add_argument("log", metavar="LOG", help="the controller log to convert")
    il.add_argument("--robot", required=True, metavar="ROBOT.toml", help="robot file (TOML): its number of cables")
    il.add_argument("--out", required=True, metavar="LOG.csv", help="the measurement log to write")
    il.add_argument("--config", metavar="CONFIG.json",
                    help="the robot's IRMA configuration: the drive ids of the cables (its active actuators) and "
                         "the transmission ratios to check the log against")
    il.add_argument("--drives", nargs="+", type=_int_in("drives", 0, what="a non-negative integer"), metavar="ID",
                    help="the drive id of each cable, in cable order (default: from --config, else the log's ids "
                         "in ascending order)")
    il.add_argument("--first-equilibrium", choices=FIRST_EQUILIBRIUM, default=FIRST_EQUILIBRIUM[0],
                    help="set (default): every logged equilibrium is a measured set (the controller recorded each "
                         "one after the platform settled, the first included, relative to its own zero): row 0 is "
                         "the first logged equilibrium, row 1 the same again with zero increments (as "
                         "'calibrate --start-as-set' would make it), lambda = the number of logged equilibria; "
                         "start: the paper's reading, the first logged equilibrium is the start only and p0 comes "
                         "from Eq. (15) after the fit, lambda = one fewer")
    il.add_argument("--json", action="store_true", help="print the report as JSON")
    il.set_defaults(func=cmd_import_log)
    return p


def main(argv=None) -> int:
    """Run the ``cdpr`` command and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments, without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success; 2 on bad input (the error is printed on stderr as one line
        ``cdpr: error: ...``, without a traceback). Bad usage exits through argparse
        (``SystemExit`` with status 2).
    """
    from .kinematics import KinematicsError
    from .robot import RobotFileError

    parser = build_parser()
    args = parser.parse_args(_positional_negatives(sys.argv[1:] if argv is None else list(argv)))
    try:
        with np.errstate(all="ignore"):  # non-finite results are reported, not warned about
            return args.func(args)
    except np.linalg.LinAlgError as exc:  # a ValueError too: first
        robot = f"{args.robot}: " if getattr(args, "robot", None) else ""
        print(f"cdpr: error: {robot}singular configuration: a linear system of the model (the statics, "
              f"Eq. 12) has no unique solution at this input ({exc})", file=sys.stderr)
        return 2
    except (CLIError, RobotFileError, KinematicsError, ValueError, OSError) as exc:
        print(f"cdpr: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
