"""The argument parser of ``cdpr``: one subparser per subcommand, the standard library only.

The parser imports neither numpy nor the library (``cdpr --help`` and ``cdpr SUBCOMMAND
--help`` start in a few tens of milliseconds); the subcommand modules it points to import
what they need when they run. The choices and defaults of the library that the help
states are written here as literals for that reason (:data:`LIBRARY_CHOICES`); a test
checks that each equals the library's own.

Negative numbers: argparse takes a token that starts with '-' and is not a plain decimal
for an option, so :func:`positional_negatives` makes every other negative number
(``-1.2e-05``, ``-inf``) a value before parsing.
"""

from __future__ import annotations

import argparse
import re

from .calibrate import cmd_calibrate, cmd_check_log
from .common import FGS_MAX_RESIDUAL, FGS_TOL, MAX_LAMBDA, MAX_STARTS
from .derive import cmd_derive
from .imports import cmd_import_log, cmd_import_robot
from .model import cmd_fgs, cmd_ik, cmd_static
from .plan import cmd_plan
from .simulate import cmd_simulate

__all__ = ["LIBRARY_CHOICES", "build_parser", "int_in", "positional_negatives"]

#: The library's choices and defaults that the help states, by where they are defined
#: (``module:NAME``, or ``module:function(argument)`` for a default argument).
LIBRARY_CHOICES = {
    "cdprlib.calibration.calibrate:GUESSES": ("eq29", "search", "pose"),
    "cdprlib.calibration.calibrate:JACOBIANS": ("analytic", "fd", "fd-sparse"),
    "cdprlib.calibration.solver:METHODS": ("schur", "scipy"),
    "cdprlib.calibration.calibrate:LOSSES": ("linear", "soft_l1", "huber", "cauchy"),
    "cdprlib.calibration.calibrate:EQ29_STARTS": 400,
    "cdprlib.calibration.calibrate:LOSS_SCALE_MIN": 0.1,
    "cdprlib.calibration.wiring:AMBIGUITY_FACTOR": 2.0,
    "cdprlib.calibration.search:SEARCH_STARTS": 32,
    "cdprlib.calibration.search:SEARCH_ROUNDS": 8,
    "cdprlib.equilibria:static_equilibria(starts)": 400,
    "cdprlib.acquisition:simulate_acquisition(starts)": 400,
    "cdprlib.io.irma.constants:FIRST_EQUILIBRIUM": ("set", "start"),
    "cdprlib.noise:F3_WEIGHT": 1e3,
    "cdprlib.noise:DECLARED_RANGE": (1e-12, 1e3),
    "cdprlib.calibration.evidence.plausibility:PLAUSIBLE": {"winch-scale": 0.05, "swivel-axis": 0.08726646259971647,
                                                            "swivel-torque": 0.1, "swivel-friction": 0.1,
                                                            "load-cell-offset": 30.0,
                                                            "inclinometer-mount": 0.08726646259971647},
    "cdprlib.calibration.blocks.swivel_torque:PRIOR": 0.03,
    "cdprlib.calibration.blocks.swivel_friction:PRIOR": 0.03,
    "cdprlib.calibration.evidence.noise_floor:REPEAT_TOL": 1e-4,
    "cdprlib.calibration.evidence.noise_floor:MIN_DOF": 2,
    "cdprlib.planning.greedy:MAX_SETS": 120,
    "cdprlib.planning.greedy:plan_acquisition(random)": 300,
    "cdprlib.planning.greedy:TimeModel(settle_s)": 4.0,
    "cdprlib.planning.greedy:TimeModel(s_per_newton)": 0.05,
    "cdprlib.planning.setpoints:MIN_CLEARANCE": 0.17453292519943295,
    "cdprlib.planning.setpoints:MIN_TENSION_Z": 1.0,
}
_C = {key.rpartition(":")[2]: value for key, value in LIBRARY_CHOICES.items() if not key.endswith(":PRIOR")}
#: The groups' default priors, by module name.
_PRIOR = {key.rpartition(".")[2].partition(":")[0]: value for key, value in LIBRARY_CHOICES.items()
          if key.endswith(":PRIOR")}

#: What argparse itself reads as a negative number (its own pattern); other negative numbers
#: (-1.2e-05, -inf, -nan, -1.) it takes for options.
_ARGPARSE_NEGATIVE = re.compile(r"^-\d+$|^-\d*\.\d+$")
#: Options whose value is a file or folder name, never a number.
_PATH_OPTIONS = frozenset({"--robot", "--log", "--out", "--truth", "--latex", "--config", "--plan"})
_POSE = ("X", "Y", "Z", "PHI", "THETA", "CHI")


def positional_negatives(argv: list[str]) -> list[str]:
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


def int_in(name: str, lo: int, hi: int | None = None, what: str = "an integer in"):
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


_STARTS = int_in("starts", 0, MAX_STARTS)
_SEED = int_in("seed", 0, what="a non-negative integer")


def _add_model_commands(sub) -> None:
    """ik, static, fgs and derive (the order of ``cdpr -h``)."""
    ik = sub.add_parser("ik", help="inverse kinematics and statics at one pose (Eqs. 1-13)")
    ik.add_argument("--robot", required=True, help="robot file (TOML)")
    ik.add_argument("--pose", required=True, nargs=6, type=float, metavar=_POSE)
    ik.add_argument("--json", action="store_true", help="print JSON")
    ik.set_defaults(func=cmd_ik)

    st = sub.add_parser("static", help="all equilibria for assigned tensions (Eq. 9), with stability")
    st.add_argument("--robot", required=True)
    st.add_argument("--tension", required=True, nargs="+", type=float, metavar="T")
    st.add_argument("--starts", type=_STARTS, default=_C["static_equilibria(starts)"],
                    help=f"number of seeded random starts, 0..{MAX_STARTS} (default {_C['static_equilibria(starts)']})")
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
    fg.add_argument("--guess", nargs=6, type=float, metavar=_POSE)
    fg.add_argument("--max-residual", type=float, default=FGS_MAX_RESIDUAL, metavar="F",
                    help=f"largest |F| (2-norm of Eq. 15: rad, m, N, N m) accepted (default {FGS_MAX_RESIDUAL:g})")
    fg.add_argument("--json", action="store_true")
    fg.set_defaults(func=cmd_fgs)

    dv = sub.add_parser("derive", help="symbolic derivation and check of Eqs. (23)-(28) and of the pulley torque model")
    dv.add_argument("--check", action="store_true", help="verify the paper's closed forms (default)")
    dv.add_argument("--fast", action="store_true", help="the quick subset of the check")
    dv.add_argument("--latex", metavar="DIR", help="write the derived forms as LaTeX into DIR")
    dv.set_defaults(func=cmd_derive)


def _add_simulate(sub) -> None:
    starts = _C["simulate_acquisition(starts)"]
    sm = sub.add_parser("simulate", help="simulate the acquisition of Sec. 4 and write a measurement log (CSV)")
    sm.add_argument("--robot", required=True, help="robot file (TOML)")
    sm.add_argument("--T0", nargs="+", type=float, metavar="T", help="start tensions, N (with --Tm and --lambda, "
                    "unless --plan)")
    sm.add_argument("--Tm", nargs="+", type=float, metavar="T", help="maximum tensions, N")
    sm.add_argument("--lambda", dest="lam", type=int_in("lambda", 1, MAX_LAMBDA), metavar="L",
                    help=f"number of measurement sets, a multiple of 2n, at most {MAX_LAMBDA}")
    sm.add_argument("--plan", metavar="PLAN.csv",
                    help="the tension set-points to visit instead of the schedule of --T0, --Tm, --lambda: a plan "
                         "file (cdprlib.io.plan: columns k,T_1..T_n in N, row k = 0 the start, a set measured at "
                         "every later row)")
    sm.add_argument("--seed", type=_SEED, default=0, help="seed of the measurement errors (default 0)")
    sm.add_argument("--start-pose", nargs=6, type=float, metavar=_POSE,
                    help="picks the start equilibrium when T0 has several stable ones")
    sm.add_argument("--starts", type=_STARTS, default=starts,
                    help=f"multi-start size for the start equilibrium, 0..{MAX_STARTS} (default {starts})")
    sm.add_argument("--dl-std", type=float, default=0.0, metavar="M", help="Gaussian error on each dl, m")
    sm.add_argument("--dsigma-std", type=float, default=0.0, metavar="RAD", help="Gaussian error on each dsigma, rad")
    sm.add_argument("--tension-std", type=float, default=0.0, metavar="N", help="error on each tension set-point, N")
    sm.add_argument("--acc-std", type=float, default=0.0, metavar="M/S2",
                    help="Gaussian error on each accelerometer component, m/s^2 (with --sensors accelerometer)")
    sm.add_argument("--sensors", metavar="LIST",
                    help="the sensors the log records, comma-separated: swivel, length, accelerometer (default "
                         "swivel,length; accelerometer adds acc_x, acc_y, acc_z)")
    sm.add_argument("--swivel-torque", nargs="+", type=float, metavar="NM",
                    help="torques on the swivel pulleys, 2n values a_1 b_1 ... a_n b_n, N m: pulley i is turned "
                         "out of its cable's plane by a_i cos(phi) + b_i sin(phi) against the cable's restoring "
                         "torque (default: free pulleys)")
    sm.add_argument("--swivel-friction", nargs="+", type=float, metavar="NM",
                    help="friction torques of the swivel pulleys' hinges, n values f_i >= 0, N m: moving into a set, "
                         "pulley i stops short of its balance by f_i (default: none)")
    sm.add_argument("--quantize", action="store_true", help="quantize dl and dsigma by the encoder resolutions")
    sm.add_argument("--swivel-bits", type=int, default=16, help="swivel encoder bits per turn (default 16)")
    sm.add_argument("--motor-bits", type=int, default=20, help="motor encoder bits per turn (default 20)")
    sm.add_argument("--drum-radius", type=float, metavar="M", help="winch drum radius, m (needed by --quantize)")
    sm.add_argument("--out", required=True, metavar="LOG.csv", help="the measurement log to write")
    sm.add_argument("--truth", metavar="TRUTH.json", help="also write the truth (p0, sigma0, l0, poses) as JSON")
    sm.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="a progress bar of the continuation over the set-points on stderr "
                         "(default: when stderr is a terminal)")
    _add_simulate_stream(sm)
    sm.set_defaults(func=cmd_simulate)


def _add_simulate_stream(sm) -> None:
    """simulate's options of a continuous controller log (``--format irma-log-2025``)."""
    sm.add_argument("--format", choices=("measurement", "irma-log-2025"), default="measurement",
                    help="measurement (default): the measurement log, one line per set; irma-log-2025: a continuous "
                         "10 Hz controller log in the IRMA lab's 2025 format (cdprlib.io.irma2025): a homing part "
                         "at rest, a gap, then the sets as ramps and holds of the set-points, the platform settling "
                         "(cdprlib.stream_simulation), with load cells and an inclinometer; read it with "
                         "'cdpr import-log --format irma-log-2025'")
    sm.add_argument("--rate", type=float, default=10.0, metavar="HZ", help="irma-log-2025: samples per second")
    sm.add_argument("--ramp-s", type=float, default=4.0, metavar="S", help="irma-log-2025: each ramp's duration, s")
    sm.add_argument("--hold-s", type=float, default=4.0, metavar="S", help="irma-log-2025: each hold's duration, s")
    sm.add_argument("--settle-tau", type=float, default=0.3, metavar="S",
                    help="irma-log-2025: the platform's settling time constant, s")
    sm.add_argument("--load-cell-std", type=float, default=0.0, metavar="N",
                    help="irma-log-2025: the load cells' Gaussian noise, N")
    sm.add_argument("--load-cell-offset", nargs="+", type=float, metavar="N",
                    help="irma-log-2025: the load cells' offsets, n values, N (default 0)")
    sm.add_argument("--incl-offset", nargs=3, type=float, metavar=("ROLL", "PITCH", "YAW"),
                    help="irma-log-2025: the inclinometer's offsets of roll, pitch and yaw, rad (default 0; the "
                         "yaw is read relative to the homing part's, so its offset cancels)")
    sm.add_argument("--incl-std", type=float, default=0.0, metavar="RAD",
                    help="irma-log-2025: the inclinometer's Gaussian noise, rad")
    sm.add_argument("--yaw-drift", type=float, default=0.0, metavar="RAD/S",
                    help="irma-log-2025: the drift of the inclinometer's yaw, rad/s")
    sm.add_argument("--unsettled", nargs="+", type=int, metavar="K",
                    help="irma-log-2025: the sets (1..lambda) whose hold is cut short, so that the platform is "
                         "still moving when the set-point moves on")
    sm.add_argument("--home-pose", nargs=6, type=float, metavar=_POSE,
                    help="irma-log-2025: the pose of the homing part, which the log's absolute lengths and "
                         "swivels refer to (default: the start pose)")


_CALIBRATE_DESCRIPTION = (
    "Calibrate the start pose from a measurement log (Eqs. 21, 15, 29). Exit status: 0 an answer that passed "
    "every check (converged, identifiable, admissible, consistent with the declared or the default noise, every "
    "estimated parameter plausible, no repeated set, the search's minimum unambiguous; the JSON has success true); 1 no "
    "answer: not converged, not identifiable, a cable would have to push at p0, the search found no start, or the "
    "minimum it chose is ambiguous (reached by too few starts, or another minimum that fits as well is a different "
    "answer) (the JSON then has success and answered false, the reason in message, and null answers); 2 bad input; 3 an answer "
    "that a check of the data warns about: residuals not consistent with the noise (the model does not explain the "
    "data: model error, or a corrupted log), a cable that would have to push at a measured set only, an estimated parameter outside its plausible range (it has "
    "absorbed something else) or more than 2 standard deviations from its prior's mean (the data want more than "
    "the prior allows), or sets that repeat others exactly (copies, left out of the fit); the JSON then has "
    "success false and answered true. checks_failed "
    "lists the failed checks (not_converged, not_identifiable, inadmissible, inconsistent, "
    "implausible_parameter, against_prior, repeated_sets, search_failed, ambiguous_minimum). The JSON carries the evidence: identifiable, condition_number, p0_std, "
    "l0_std, sigma0_std, residual_rms, outliers, consistent, admissible, min_tension; guess (eq29, pose, search) "
    "and, for a tension-free guess, search (starts, converged, reached_best, tolerance, minima, best_cost, "
    "next_best_cost, next_best_p0_distance, next_best_p0_angle, skipped_inadmissible, admissible, seed, rounds, "
    "chi2, dof, p_value, chi2_gap, separation, threshold, ambiguous, ambiguity); noise_floor, the noise the log "
    "shows by itself at its near-repeated poses (see --noise; null without swivel columns). time_s "
    "is the solve alone (the guess is not timed).")


def _add_calibrate_guess(ca) -> None:
    """The options of the initial guess."""
    ca.add_argument("--guess", choices=_C["GUESSES"], default=None,
                    help="the initial guess: eq29, the equilibria of the set-points by continuation (Eq. 29; needs "
                         "the log's T columns in newtons); search, a seeded multi-start over start poses that uses "
                         "no tension (--starts, --seed; --start-pose adds one start); pose, the same from "
                         "--start-pose alone. Default: eq29, or pose for a log not in newtons given --start-pose")
    ca.add_argument("--guess-T0", nargs="+", type=float, metavar="T",
                    help="assumed start tension for the guess of Eq. (29): the set-points are rebuilt by Sec. 4 "
                         "from it")
    ca.add_argument("--start-pose", nargs=6, type=float, metavar=_POSE,
                    help="with eq29: the guess's start equilibrium is the one reached from it (one static solve, "
                         "its stability checked, no multi-start): the start pose computed once beforehand "
                         "(cdpr static --tension T0), or the pick when several are stable; with pose (or a log not "
                         "in newtons): the start of the tension-free guess; with search: one more start")
    ca.add_argument("--starts", type=_STARTS, default=None,
                    help=f"eq29: multi-start size for the guess's start equilibrium (default {_C['EQ29_STARTS']}); "
                         f"search: the start poses of a round (default {_C['SEARCH_STARTS']}; more rounds, up to "
                         f"{_C['SEARCH_ROUNDS']}, while the minimum found is not settled); 0..{MAX_STARTS}")
    ca.add_argument("--start-as-set", action="store_true",
                    help="put the start equilibrium into the fit of Eq. (21) as a measured set too (its increments "
                         "are zero), instead of using it only in Eq. (15) for p0; the log's sets k = 1..lam are then "
                         "numbered k = 2..lam + 1 in the output (this is how the IRMA lab's homing code treats a "
                         "run; a log from 'cdpr import-log' holds its start as a set already, unless imported "
                         "with --first-equilibrium start)")
    ca.add_argument("--seed", type=_SEED, default=0,
                    help="seed of those starts, a non-negative integer (default 0)")


def _add_calibrate_groups(ca) -> None:
    """calibrate's options of the parameter groups: --estimate, --prior, --plausible."""
    ca.add_argument("--estimate", metavar="LIST",
                    help="parameter groups estimated with the start pose, comma-separated: winch-scale (one factor "
                         "per winch), swivel-axis (two tilt angles per pulley), swivel-torque (the torque a cos(phi) "
                         "+ b sin(phi) N m of each pulley's bracket, which turns it out of the cable's plane), "
                         "swivel-friction (each pulley hinge's friction, N m), load-cell-offset (one offset per load cell, "
                         "N, with --sensors ...,load-cell), inclinometer-mount (the inclinometer's mounting rotation "
                         "Rx(alpha) Ry(beta) on the platform, rad, with --sensors ...,inclinometer); checked for identifiability first")
    ca.add_argument("--prior", action="append", metavar="GROUP=STD",
                    help="a Gaussian prior on an estimated group about its nominal values, STD in the group's unit "
                         "(relative, rad, N m), or GROUP=none for none; the fit is then the MAP, its rows weighted "
                         "by the declared noise or the default one, and the JSON's prior says how much of each "
                         f"parameter the prior decides. Defaults: swivel-torque={_PRIOR['swivel_torque']:g}, "
                         f"swivel-friction={_PRIOR['swivel_friction']:g}, none on the others; repeatable")
    plausible = _C["PLAUSIBLE"]
    ca.add_argument("--plausible", action="append", metavar="GROUP=LIMIT",
                    help="the plausible range of an estimated group, which an estimate must not leave "
                         f"(check implausible_parameter): winch-scale=F, |factor - 1| <= F (default "
                         f"{plausible['winch-scale']:g}); swivel-axis=A, each swivel axis tilted at most A rad, or "
                         f"A deg written 5deg (default {plausible['swivel-axis']:.4g} rad, 5 deg); swivel-torque=T, "
                         f"each bracket torque's amplitude at most T N m (default {plausible['swivel-torque']:g}); "
                         f"swivel-friction=F, each |f_i| <= F N m (default {plausible['swivel-friction']:g}); "
                         f"load-cell-offset=C, each |c_i| <= C N (default {plausible['load-cell-offset']:g}); "
                         f"inclinometer-mount=A, abs(alpha), abs(beta) <= A rad, or A deg written 5deg (default "
                         f"{plausible['inclinometer-mount']:.4g} rad, 5 deg); "
                         "repeatable")
    ca.add_argument("--model-spread", action="store_true",
                    help="refit under the model's choices a careful user could defend (the weightings unweighted, "
                         "default-noise and scaled: 1 mm, 0.1 deg, 1 %% of m g; each parameter group that the "
                         "sensors allow, with a prior) and report how far p0 moves (JSON model_spread, with the "
                         "largest change named as a swing about an axis), and p0_std_total, which includes it; "
                         "check model_uncertainty (exit 3) when it dominates p0_std. For real logs: a few refits")


def _add_sigmas(ca, encoders_only: bool = False) -> None:
    """The declared noise of each sensor, ``--sigma-*`` (calibrate's; plan's without the inclinometer
    and the load cells, which a plan cannot use yet: ``encoders_only``)."""
    ca.add_argument("--sigma-length", type=float, metavar="M",
                    help="declared noise (std) of each cable-length increment, m: weights the fit, standardizes "
                         "the residuals and gives the uncertainty (with --sigma-swivel)")
    ca.add_argument("--sigma-swivel", type=float, metavar="RAD",
                    help="declared noise (std) of each swivel-angle increment, rad (with --sigma-length)")
    ca.add_argument("--sigma-acc", type=float, metavar="M/S2",
                    help="declared noise (std) of each accelerometer component, m/s^2")
    ca.add_argument("--sigma-tension", type=float, metavar="N",
                    help="declared noise (std) of each measured tension (sensor 'tension'), N; every declared "
                         f"noise is within {_C['DECLARED_RANGE'][0]:g} .. {_C['DECLARED_RANGE'][1]:g} (SI units)")
    if encoders_only:
        ca.set_defaults(sigma_incl=None, sigma_load_cell=None)
        return
    ca.add_argument("--sigma-incl", type=float, metavar="RAD",
                    help="declared noise (std) of each inclinometer angle (sensor 'inclinometer'), rad")
    ca.add_argument("--sigma-load-cell", type=float, metavar="N",
                    help="declared noise (std) of each load-cell reading (sensor 'load-cell'), N")


def _add_plan(sub) -> None:
    pl = sub.add_parser("plan", help="plan the acquisition: safe set-points that reach a p0 target in few sets",
                        description="Choose tension set-points, one after the other, until the predicted std of the "
                        "start pose meets --target-p0-std (cdprlib.planning): each a stable equilibrium reached by "
                        "continuation from the previous one, within the tension limits, clear of the swivel axes and "
                        "inside the box. Exit 0: the target is met (or, with --log, the next set-point is proposed or "
                        "the acquisition can stop); 3: the plan or proposal is written but the target cannot be met "
                        "within the limits (the report gives the best std reached); 1: no safe plan can start; "
                        "2: bad input.")
    pl.add_argument("--robot", required=True, help="robot file (TOML)")
    pl.add_argument("--T0", nargs="+", type=float, metavar="T", help="start tensions, N (with --log: the log's)")
    pl.add_argument("--tension-min", nargs="+", type=float, required=True, metavar="T",
                    help="the lowest tension of each cable, N (one value for all)")
    pl.add_argument("--tension-max", nargs="+", type=float, required=True, metavar="T",
                    help="the highest tension of each cable, N (one value for all)")
    pl.add_argument("--box", nargs=6, type=float, metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
                    help="the workspace box of the platform's reference point, base frame, m")
    clearance = round(_C["MIN_CLEARANCE"] * 180.0 / 3.141592653589793, 9)
    pl.add_argument("--min-clearance", type=float, default=clearance, metavar="DEG",
                    help=f"the smallest angle between a cable and its swivel axis, deg (default {clearance:g})")
    pl.add_argument("--min-tension-z", type=float, default=_C["MIN_TENSION_Z"], metavar="Z",
                    help="the smallest tension determinacy of a set: each cable's tension at least Z times the std "
                         "its own readings leave it (below 1 the statics barely fixes the tensions and the "
                         f"calibration may not converge; 0: no check; default {_C['MIN_TENSION_Z']:g})")
    pl.add_argument("--target-p0-std", nargs=2, type=float, required=True, metavar=("M", "RAD"),
                    help="the largest std of a position coordinate (m) and of an angle (rad) of p0")
    pl.add_argument("--sensors", metavar="LIST", default="swivel,length",
                    help="the calibration's sensors, among swivel, length, accelerometer, tension (default "
                         "swivel,length)")
    pl.add_argument("--estimate", metavar="LIST", help="parameter groups the calibration will estimate")
    pl.add_argument("--prior", action="append", metavar="GROUP=STD", help="as calibrate's")
    _add_sigmas(pl, encoders_only=True)
    pl.add_argument("--settle-s", type=float, default=_C["TimeModel(settle_s)"], metavar="S",
                    help=f"seconds to settle per set (default {_C['TimeModel(settle_s)']:g})")
    pl.add_argument("--s-per-newton", type=float, default=_C["TimeModel(s_per_newton)"], metavar="S",
                    help="seconds per newton of the largest tension change of a move (default "
                         f"{_C['TimeModel(s_per_newton)']:g})")
    pl.add_argument("--max-sets", type=int_in("max-sets", 1, MAX_LAMBDA), default=_C["MAX_SETS"], metavar="K",
                    help=f"the largest number of sets (default {_C['MAX_SETS']})")
    pl.add_argument("--candidates", type=int_in("candidates", 0, 100000), default=_C["plan_acquisition(random)"],
                    metavar="C", help=f"random candidate set-points (default {_C['plan_acquisition(random)']}; the "
                                      "box's corners and the one-cable set-points are always candidates)")
    pl.add_argument("--seed", type=_SEED, default=0, help="seed of the random candidates (default 0)")
    pl.add_argument("--start-pose", nargs=6, type=float, metavar=_POSE,
                    help="picks the start equilibrium when T0 has several stable ones")
    pl.add_argument("--log", metavar="PARTIAL.csv",
                    help="sequential mode: the sets measured so far (a measurement log in N); propose the next "
                         "set-point, or say that the target is met and the acquisition can stop")
    pl.add_argument("--out", metavar="PLAN.csv",
                    help="the plan file to write (k,T_1..T_n; with --log: the log's set-points and the next one)")
    pl.add_argument("--report", metavar="REPORT.json", help="the report file to write (JSON)")
    pl.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    pl.set_defaults(func=cmd_plan, noise=None)


def _add_calibrate_noise(ca) -> None:
    """The options of the declared noise: ``--sigma-*``, or ``--noise from-repeats`` (the log's noise floor)."""
    _add_sigmas(ca)
    ca.add_argument("--sigma-equilibrium", type=float, metavar="N",
                    help="with the declared noise: the tolerance of the equilibrium rows (Eq. 13; N for a force "
                         "row, N m for a moment row), whose weight is its inverse (default "
                         f"{1 / _C['F3_WEIGHT']:g}: the rows are exact to 1 mN m)")
    ca.add_argument("--noise", choices=("from-repeats",), default=None,
                    help="from-repeats: declare the noise floor the log shows by itself as the noise of the "
                         "swivel, length (and accelerometer) rows of the fit, instead of --sigma-length, "
                         "--sigma-swivel, --sigma-acc (it goes with none of them; --sigma-tension may be added): the "
                         "pooled within-group standard deviation of each sensor's readings over the near-repeated "
                         "poses, the groups of sets (the start k = 0 included) whose swivel increments all agree "
                         "within --repeat-tol (cdprlib.calibration.evidence.noise_floor; the JSON's noise_floor, "
                         "reported with or without this option). Exit 2, saying why, when a sensor of the fit has "
                         f"no repeats, fewer than {_C['MIN_DOF']} degrees of freedom, or a zero spread")
    ca.add_argument("--repeat-tol", type=float, default=None, metavar="RAD",
                    help="the largest difference of a swivel increment between two sets of one near-repeated "
                         f"pose, rad, > 0 (default {_C['REPEAT_TOL']:g}: one count of a 16-bit swivel encoder)")


def _add_calibrate(sub) -> None:
    ca = sub.add_parser("calibrate", help="calibrate the start pose from a measurement log (Eqs. 21, 15, 29)",
                        description=_CALIBRATE_DESCRIPTION)
    ca.add_argument("--robot", required=True, help="robot file (TOML)")
    ca.add_argument("--log", required=True, metavar="LOG.csv", help="measurement log")
    _add_calibrate_guess(ca)
    ca.add_argument("--jacobian", choices=_C["JACOBIANS"], default="analytic")
    ca.add_argument("--method", choices=_C["METHODS"], default="schur",
                    help="schur: the arrow-structured solver (default); scipy: least_squares (reference)")
    _add_calibrate_noise(ca)
    ca.add_argument("--exclude", nargs="+", type=int, metavar="K",
                    help="leave the sets k = K ... out of the fit (1..lambda; the start k = 0 cannot be); the "
                         "JSON lists them ('excluded') and gives each remaining set's number in the log "
                         "('set_numbers'), since the output numbers the sets that remain 1..lambda'")
    ca.add_argument("--sensors", metavar="LIST",
                    help="the measurement blocks, comma-separated: swivel, length, accelerometer, tension, "
                         "inclinometer (roll, pitch), yaw (the inclinometer's relative yaw_rel, with an offset; it "
                         "drifts), load-cell (tau_i) (the equilibrium condition always); default: what the log "
                         "holds (swivel,length when both)")
    _add_calibrate_groups(ca)
    ca.add_argument("--loss", choices=_C["LOSSES"], default="linear",
                    help="robust loss, as scipy names them (default linear: least squares)")
    ca.add_argument("--loss-scale", type=float, default=3.0, metavar="K",
                    help="the robust loss's scale, in standard deviations of the (declared or default) noise, "
                         f">= {_C['LOSS_SCALE_MIN']:g} (default 3)")
    ca.add_argument("--json", action="store_true", help="print JSON on stdout")
    ca.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bars on stderr of the guess's continuation over the set-points and of the "
                         "solver's iterations (default: when stderr is a terminal)")
    ca.set_defaults(func=cmd_calibrate)

    ck = sub.add_parser(
        "check-log", help="the wiring check: refit a log with its cables relabelled and its encoder signs flipped",
        description="Refit a measurement log with its cables permuted (each cable's T, dl and dsigma columns "
                    "together) and with each swivel and winch encoder's sign flipped, one at a time "
                    "(cdprlib.calibration.wiring; n! - 1 + 2n calibrations, a few seconds for 3 cables). Exit "
                    "status: 0 the log's own labelling fits clearly best; 3 another labelling fits better (the "
                    "likely wiring) or comes within --factor of its cost (ambiguous cable order); 1 no answer for "
                    "the log's own labelling and none fits better; 2 bad input.")
    ck.add_argument("--robot", required=True, help="robot file (TOML)")
    ck.add_argument("--log", required=True, metavar="LOG.csv", help="measurement log")
    ck.add_argument("--guess", choices=_C["GUESSES"], default=None, help="the initial guess of each calibration "
                    "(as calibrate's)")
    ck.add_argument("--start-pose", nargs=6, type=float, metavar=_POSE, help="as calibrate's")
    ck.add_argument("--seed", type=_SEED, default=0, help="as calibrate's")
    ck.add_argument("--sigma-length", type=float, metavar="M", help="declared noise, as calibrate's")
    ck.add_argument("--sigma-swivel", type=float, metavar="RAD", help="declared noise, as calibrate's")
    ck.add_argument("--factor", type=float, default=_C["AMBIGUITY_FACTOR"],
                    help="another labelling whose cost is below this factor times the log's is ambiguous "
                         f"(default {_C['AMBIGUITY_FACTOR']:g})")
    ck.add_argument("--json", action="store_true", help="print JSON on stdout")
    ck.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="a progress bar over the refits on stderr (default: when stderr is a terminal)")
    ck.set_defaults(func=cmd_check_log, exclude=None, start_as_set=False, sigma_acc=None, sigma_tension=None,
                    sigma_incl=None, sigma_load_cell=None, noise=None, repeat_tol=None)


def _add_imports(sub) -> None:
    ir = sub.add_parser(
        "import-robot", help="convert another program's robot description into a robot file (TOML)",
        description="Convert another program's robot description into a robot file (TOML). --format irma-json: "
                    "the IRMA lab's JSON configuration, 2019 or later layout (active actuators in their order, pulley "
                    "frames made orthonormal, gravity from grav_ax or gravity_axis, rotation_parametrization at the "
                    "top level or under platform); prints what was found and every key not used "
                    "(cdprlib.io.irma). --format irma-mat: the IRMA lab's 2025 robot model, a MAT v5 file holding "
                    "the struct s (platform, pulleys; the file holds no gravity: 9.81 m/s^2 along -z is assumed "
                    "unless --gravity is given, and said; cdprlib.io.irma2025). Exit status 0, or 2 on bad input "
                    "(file, line and key or field named).")
    ir.add_argument("--format", required=True, choices=("irma-json", "irma-mat"), help="the input's format")
    ir.add_argument("config", metavar="CONFIG", help="the robot description to convert (CONFIG.json or MODEL.mat)")
    ir.add_argument("--out", required=True, metavar="ROBOT.toml", help="the robot file to write")
    ir.add_argument("--gravity", nargs="+", type=float, metavar="G",
                    help="irma-mat only: the gravity, g (m/s^2 along -z) or its 3 components in the base frame "
                         "(default 9.81 along -z, an assumption the report states)")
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
                    "transmission ratios; cdprlib.io.irma); every unsettled reading (a drive still moving, in mm/s) "
                    "and slack cable (a torque that pushes or is near zero) is also said on stderr and written to "
                    "the log as a flag line ('# unsettled: k=...', '# slack: k=...'). Exit status 0, or 2 on bad "
                    "input (file, line and field named).")
    il.add_argument("--format", required=True, choices=("irma-log", "irma-log-2025"), help="the input's format")
    il.add_argument("log", metavar="LOG", help="the controller log to convert")
    il.add_argument("--robot", required=True, metavar="ROBOT.toml", help="robot file (TOML): its number of cables")
    il.add_argument("--out", required=True, metavar="LOG.csv", help="the measurement log to write")
    il.add_argument("--config", metavar="CONFIG.json",
                    help="the robot's IRMA configuration: the drive ids of the cables (its active actuators; "
                         "log drive ids that are not their indices are matched to them in order, and the match is "
                         "said) and the transmission ratios to check the log against")
    il.add_argument("--drives", nargs="+", type=int_in("drives", 0, what="a non-negative integer"), metavar="ID",
                    help="the drive id of each cable, in cable order (default: from --config, else the log's ids "
                         "in ascending order)")
    il.add_argument("--first-equilibrium", choices=_C["FIRST_EQUILIBRIUM"], default=_C["FIRST_EQUILIBRIUM"][0],
                    help="set (default): every logged equilibrium is a measured set (the controller recorded each "
                         "one after the platform settled, the first included, relative to its own zero): row 0 is "
                         "the first logged equilibrium, row 1 the same again with zero increments (as "
                         "'calibrate --start-as-set' would make it), lambda = the number of logged equilibria; "
                         "start: the paper's reading, the first logged equilibrium is the start only and p0 comes "
                         "from Eq. (15) after the fit, lambda = one fewer")
    il.add_argument("--targets", metavar="FILE",
                    help="irma-log-2025: the run's target set-points, a CSV of one configuration (n numbers, N) "
                         "per line in visiting order, or the lab's MAT file of them (out.static_tensions): the "
                         "equilibria are matched to them, and the targets never reached are said")
    il.add_argument("--picks", metavar="FILE",
                    help="irma-log-2025: explicit equilibria instead of the detected ones, the 0-based sample "
                         "indices into the experiment part (numbers separated by commas, spaces or lines; "
                         "--one-based for 1-based ones); the detection is still reported against them")
    il.add_argument("--one-based", action="store_true", help="the --picks are 1-based")
    il.add_argument("--pick-mode", choices=("last", "mean"), default="last",
                    help="irma-log-2025: a detected equilibrium's value is its settled window's last sample "
                         "(default) or the window's mean (cdprlib.io.detect)")
    il.add_argument("--no-winch-correction", action="store_true",
                    help="irma-log-2025: the logged cable lengths as they are (default: the counts times the "
                         "corrected winch ratio)")
    il.add_argument("--home-pose", nargs=6, type=float, metavar=_POSE,
                    help="irma-log-2025: the pose of the homing part, which the absolute lengths and swivels refer "
                         "to (default: the lab's homing pose, 0 0 -0.119 0 0 0)")
    il.add_argument("--swivel-sign", type=int, choices=(-1, 1), default=-1,
                    help="irma-log-2025: the model's swivel is this sign times the logged pulley angle (default -1)")
    il.add_argument("--json", action="store_true", help="print the report as JSON")
    il.set_defaults(func=cmd_import_log)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``cdpr`` command: one subcommand per task (see ``cdpr -h``)."""
    p = argparse.ArgumentParser(
        prog="cdpr",
        description="Suspended under-actuated CDPR model and self-calibration (Idà, Merlet, Carricato, CableCon 2019).",
    )
    sub = p.add_subparsers(dest="command", required=True)
    _add_model_commands(sub)
    _add_simulate(sub)
    _add_plan(sub)
    _add_calibrate(sub)
    _add_imports(sub)
    return p
