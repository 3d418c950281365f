"""The cdpr command: JSON keys, exit statuses, no tracebacks."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from cdprlib.cli import main
from conftest import P0_PAPER, PAPER_ROBOT

P0 = [repr(float(v)) for v in P0_PAPER]  # the paper's p0 as command-line words


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_ik_json(capsys):
    code, out, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *P0, "--json")
    assert code == 0
    d = json.loads(out)
    assert set(d) == {"l", "sigma", "psi", "tension", "static_residual"}
    assert len(d["l"]) == 3 and len(d["static_residual"]) == 3
    np.testing.assert_allclose(d["l"], [1.470, 1.509, 1.543], atol=2e-3)
    np.testing.assert_allclose(d["tension"], [40, 40, 40], atol=0.1)


def test_static_json_stable_first(capsys):
    code, out, err = run(capsys, "static", "--robot", str(PAPER_ROBOT), "--tension", "40", "40", "40", "--starts", "100", "--json")
    assert code == 0
    sols = json.loads(out)["solutions"]
    assert sols and {"pose", "l", "sigma", "residual_max", "stable", "stable_locked", "min_eigenvalue"} <= set(sols[0])
    assert sols[0]["stable"] and not any(s["stable"] for s in sols[1:])
    assert "equilibria" in err  # progress on stderr, not stdout


def test_static_table(capsys):
    code, out, _ = run(capsys, "static", "--robot", str(PAPER_ROBOT), "--tension", "40", "40", "40", "--starts", "20")
    assert code == 0 and "stable" in out and "min eig" in out


@pytest.fixture(scope="module")
def p_eq():
    """The stable equilibrium for T0 = 40 N as command-line words (the printed p0 is rounded: it is
    no exact equilibrium, so sigma and l of it are inconsistent with Eq. 15 at the 1e-4 level)."""
    from cdprlib import load_robot
    from cdprlib.continuation import start_equilibrium

    return [repr(float(v)) for v in start_equilibrium(load_robot(PAPER_ROBOT), [40.0, 40.0, 40.0], starts=100)]


def test_fgs_json(capsys, p_eq):
    code, out, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *p_eq, "--json")
    ik = json.loads(out)
    code, out, _ = run(capsys, "fgs", "--robot", str(PAPER_ROBOT), "--sigma", *map(str, ik["sigma"]),
                       "--length", *map(str, ik["l"]), "--guess", *P0, "--json")
    assert code == 0
    d = json.loads(out)
    assert set(d) == {"pose", "residual_norm", "tension"} and len(d["pose"]) == 6


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["ik", "--robot", "/no/such/file.toml", "--pose", *P0], "does not exist"),
        (["static", "--robot", str(PAPER_ROBOT), "--tension", "40", "40"], "3 values"),
        (["static", "--robot", str(PAPER_ROBOT), "--tension", "40", "-4", "40"], "> 0"),
        (["ik", "--robot", str(PAPER_ROBOT), "--pose", "-2.55", "0.117", "0.556", "0", "0", "0"], "cable 1"),
        (["fgs", "--robot", str(PAPER_ROBOT), "--sigma", "0", "0", "0", "--length", "1", "1"], "3 values"),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, argv, msg):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert msg in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_robot_file_via_subprocess(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_ROBOT.read_text().replace("radius = 0.025", "radius = -0.025", 1))
    proc = subprocess.run([sys.executable, "-m", "cdprlib", "ik", "--robot", str(bad), "--pose", *P0],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "bad.toml" in proc.stderr and "cable 1" in proc.stderr and "radius" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_negative_numbers_in_scientific_notation(capsys):
    pose = ["-1.363", "0.963", "-4.60e-01", "-5.6e-2", "-0.069", "-0.557"]
    code, out, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *pose, "--json")
    assert code == 0
    code2, out2, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *P0[:2], "-0.460", "-0.056", *P0[4:], "--json")
    assert json.loads(out) == json.loads(out2)
    # a lone negative value in scientific notation is a value, not an option
    code3, out3, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *P0[:5], "-5.57e-01", "--json")
    assert code3 == 0 and json.loads(out3) == json.loads(out2)


def strict_json(text):
    """The one JSON document of ``text``; NaN and Infinity are refused (they are not JSON)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_ik_pose_too_far_is_reported_invalid_and_prints_nothing(capsys):
    code, out, err = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", "1e300", "0", "0", "0", "0", "0",
                         "--json")
    assert (code, out) == (2, "")
    assert "cable 1" in err and "floating point" in err and "np.float64" not in err and err.count("\n") == 1


def test_json_writer_refuses_non_finite_values_naming_the_field(capsys):
    from cdprlib.cli import CLIError, print_json

    with pytest.raises(CLIError, match=r"solutions\[1\]\.min_eigenvalue_locked = inf"):
        print_json({"solutions": [{"min_eigenvalue_locked": 1.0}, {"pose": [0.0], "min_eigenvalue_locked": math.inf}]})
    with pytest.raises(CLIError, match=r"not finite.*: l\[2\] = nan"):
        print_json({"l": [1.0, 2.0, math.nan]})
    assert capsys.readouterr().out == ""  # nothing at all, not half a document
    print_json({"l": [1.0, 2.0], "ok": True, "none": None})
    assert strict_json(capsys.readouterr().out) == {"l": [1.0, 2.0], "ok": True, "none": None}


def test_absurd_robot_files_are_refused_at_load_naming_file_and_field(tmp_path, capsys):
    text = PAPER_ROBOT.read_text(encoding="utf-8")
    far = tmp_path / "far.toml"
    far.write_text(text.replace("d = [-2.030, -0.170, 0.806]", "d = [-1e300, 0, 0]", 1), encoding="utf-8")
    assert far.read_text() != text
    code, out, err = run(capsys, "ik", "--robot", str(far), "--pose", *P0, "--json")
    assert (code, out) == (2, "")
    assert "far.toml" in err and "cable 1" in err and "'d'" in err and err.count("\n") == 1
    # seven cables: the paper's three, repeated (the model holds for n = 1..5)
    head, _, cables = text.partition("[[cables]]")
    seven = tmp_path / "seven.toml"
    seven.write_text(head + "[[cables]]" + ("[[cables]]".join([cables] * 3)).rsplit("[[cables]]", 2)[0],
                     encoding="utf-8")
    assert seven.read_text().count("[[cables]]") == 7
    code, out, err = run(capsys, "static", "--robot", str(seven), "--tension", *["40"] * 7, "--starts", "5",
                         "--json")
    assert (code, out) == (2, "")
    assert "seven.toml" in err and "'cables'" in err and "1..5" in err and err.count("\n") == 1


def run_argv(capsys, *argv):
    """main(argv) with argparse's exit (SystemExit) turned into the status, like the shell sees it."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("argv", [
    ["static", "--robot", str(PAPER_ROBOT), "--tension", "40", "40", "40", "--starts", "1000000000", "--json"],
    ["simulate", "--robot", str(PAPER_ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80", "--lambda",
     "12", "--starts", "100001", "--out", "{tmp}/never-written.csv"],
    ["calibrate", "--robot", str(PAPER_ROBOT), "--log", "{tmp}/never-read.csv", "--starts", "-3"],
])
def test_starts_is_bounded(capsys, tmp_path, argv):
    code, out, err = run_argv(capsys, *(a.replace("{tmp}", str(tmp_path)) for a in argv))
    assert not list(tmp_path.iterdir())
    assert (code, out) == (2, "")
    assert "argument --starts" in err and "0..100000" in err and "Traceback" not in err


def test_lambda_is_bounded(capsys, tmp_path):
    code, out, err = run_argv(capsys, "simulate", "--robot", str(PAPER_ROBOT), "--T0", "40", "40", "40", "--Tm",
                              "80", "80", "80", "--lambda", "6000000000", "--out", str(tmp_path / "x.csv"))
    assert (code, out) == (2, "")
    assert "argument --lambda" in err and "1000000" in err and not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("command", [
    ["static", "--robot", str(PAPER_ROBOT), "--tension", "40", "40", "40", "--starts", "3"],
    ["simulate", "--robot", str(PAPER_ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80", "--lambda",
     "12", "--out", "{tmp}/never-written.csv"],
])
def test_negative_seed_names_the_option(capsys, tmp_path, command):
    code, out, err = run_argv(capsys, *(a.replace("{tmp}", str(tmp_path)) for a in command), "--seed", "-1")
    assert not list(tmp_path.iterdir())
    assert (code, out) == (2, "")
    assert "argument --seed" in err and "non-negative" in err and "Traceback" not in err


@pytest.mark.parametrize("value", ["-inf", "-Infinity", "-nan"])
def test_negative_non_finite_numbers_are_values_not_options(capsys, value):
    code, out, err = run_argv(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", value, *P0[1:], "--json")
    assert (code, out) == (2, "")
    assert "--pose must be finite numbers" in err and err.count("\n") == 1


@pytest.mark.parametrize("value,same", [("-1.", "-1.0"), ("-1_3.63e-1", "-1.363")])
def test_negative_numbers_in_any_float_syntax_are_values(capsys, value, same):
    code, out, err = run_argv(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", value, *P0[1:], "--json")
    code2, out2, _ = run_argv(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", same, *P0[1:], "--json")
    assert code == code2 == 0, err
    assert strict_json(out) == strict_json(out2)


def test_negative_numbers_keep_their_exact_value(capsys):
    code, out, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *P0[:5], "-5.57e-01", "--json")
    code2, out2, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *P0[:5], "-0.557", "--json")
    assert code == code2 == 0 and strict_json(out) == strict_json(out2)


def test_fgs_that_stops_at_a_nonzero_residual_is_a_failure(capsys):
    """Lengths no pose can have: the solver stops at a stationary point; that is no answer."""
    code, out, err = run(capsys, "fgs", "--robot", str(PAPER_ROBOT), "--sigma", "0", "0", "0",
                         "--length", "1e9", "1e9", "1e9", "--json")
    assert (code, out) == (1, "")
    assert "residual |F| = " in err and "> 1e-06" in err and err.count("\n") == 1
    m = re.search(r"residual \|F\| = ([0-9.e+-]+)", err)
    assert float(m.group(1)) > 1e-6


def _ik_json(capsys, pose):
    code, out, _ = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *pose, "--json")
    assert code == 0
    return strict_json(out)


def test_fgs_residual_threshold_is_an_option(capsys, p_eq):
    ik = _ik_json(capsys, p_eq)
    length = [repr(v + (1e-4 if i == 0 else 0.0)) for i, v in enumerate(ik["l"])]  # 0.1 mm inconsistent
    argv = ["fgs", "--robot", str(PAPER_ROBOT), "--sigma", *map(repr, ik["sigma"]), "--length", *length,
            "--guess", *P0, "--json"]
    code, out, err = run(capsys, *argv)
    assert (code, out) == (1, "") and "> 1e-06" in err
    code, out, err = run(capsys, *argv, "--max-residual", "1e-3")
    res = strict_json(out)
    assert code == 0 and 1e-6 < res["residual_norm"] <= 1e-3


def test_fgs_consistent_data_reach_the_solver_tolerance(capsys, p_eq):
    ik = _ik_json(capsys, p_eq)
    data = ["fgs", "--robot", str(PAPER_ROBOT), "--sigma", *map(repr, ik["sigma"]), "--length", *map(repr, ik["l"])]
    for guess in (["--guess", *P0], []):  # near the answer, and the multi-start
        code, out, err = run(capsys, *data, *guess, "--json")
        res = strict_json(out)
        assert code == 0 and res["residual_norm"] < 1e-9, err
        np.testing.assert_allclose(res["pose"], [float(v) for v in p_eq], atol=1e-8)


def test_fgs_of_the_rounded_printed_pose_is_no_solution(capsys):
    """sigma, l of the printed (rounded) p0 with Eq. (15)'s statics: the least-squares
    minimum is |F| = 2e-4, inconsistent data, which is reported, not printed as an answer."""
    ik = _ik_json(capsys, P0)
    code, out, err = run(capsys, "fgs", "--robot", str(PAPER_ROBOT), "--sigma", *map(repr, ik["sigma"]),
                         "--length", *map(repr, ik["l"]), "--guess", *P0, "--json")
    assert (code, out) == (1, "")
    assert re.search(r"residual \|F\| = 0\.000205 > 1e-06", err)


def test_a_robot_with_one_cable_twice_is_refused_at_load(tmp_path, capsys):
    """Two cables through the same pulley point to the same attachment: J_a (Eq. 12) is singular everywhere."""
    text = PAPER_ROBOT.read_text(encoding="utf-8")
    bad = tmp_path / "twins.toml"
    # cable 2 gets cable 1's pulley point, and its attachment point a' is that of cable 1 too
    bad.write_text(text.replace("d = [0.066, 0.920, 0.757]", "d = [-2.030, -0.170, 0.806]", 1)
                   .replace("attachment = [0.251, 0.153, 0.250]", "attachment = [0.020, -0.287, 0.25]", 1),
                   encoding="utf-8")
    code, out, err = run(capsys, "ik", "--robot", str(bad), "--pose", *P0, "--json")
    assert (code, out) == (2, "")
    assert "twins.toml" in err and "cable 2" in err and err.count("\n") == 1


def test_a_singular_linear_system_is_reported_with_the_robot_file(capsys, monkeypatch):
    """Any LinAlgError (a ValueError too) is reported as what it is, naming the robot file."""
    import cdprlib.equilibria

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(cdprlib.equilibria, "static_equilibria", singular)
    code, out, err = run(capsys, "static", "--robot", str(PAPER_ROBOT), "--tension", "40", "40", "40", "--json")
    assert (code, out) == (2, "")
    last = err.splitlines()[-1]  # after the progress line of `static`
    assert last.startswith(f"cdpr: error: {PAPER_ROBOT}: singular configuration") and "Singular matrix" in last


def test_a_pose_where_the_statics_is_singular_is_named(capsys):
    # 1e20 m away every cable points the same way: J_a (Eq. 12) is singular in floating point
    code, out, err = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", "-1.363", "1e20", "1e20", "0", "0", "0",
                         "--json")
    assert (code, out) == (2, "")
    assert "pose [-1.363, 1e+20, 1e+20, 0.0, 0.0, 0.0]" in err and "singular" in err and err.count("\n") == 1


def test_fgs_that_meets_a_singular_pose_has_no_solution(capsys):
    code, out, err = run(capsys, "fgs", "--robot", str(PAPER_ROBOT), "--sigma", "0.85", "0.69", "-0.76",
                         "--length", "1.47", "1.51", "1e20", "--json")
    assert (code, out) == (1, "")
    assert err.startswith("cdpr: fgs: no solution") and err.count("\n") == 1


def test_simulate_truth_with_a_non_finite_value_is_not_written(tmp_path, capsys, monkeypatch):
    from cdprlib.acquisition import Acquisition

    monkeypatch.setattr(Acquisition, "truth", lambda self: {"p0": [0.0, math.nan], "poses": []})
    truth = tmp_path / "truth.json"
    code, out, err = run(capsys, "simulate", "--robot", str(PAPER_ROBOT), "--T0", "40", "40", "40", "--Tm", "80",
                         "80", "80", "--lambda", "12", "--start-pose", *P0, "--out", str(tmp_path / "log.csv"),
                         "--truth", str(truth))
    assert (code, out) == (2, "") and not truth.exists()
    assert not (tmp_path / "log.csv").exists()  # both files or neither
    assert "p0[1] = nan" in err.splitlines()[-1] and "truth.json not written" in err


# ------------------------------------------------------------------ startup, the library's policy

HELP_PROBE = """
import contextlib, io, sys
from cdprlib.cli import main
names = [None, "ik", "static", "fgs", "derive", "simulate", "calibrate", "check-log", "import-robot", "import-log"]
for name in names:
    with contextlib.redirect_stdout(io.StringIO()) as out:
        try:
            main(["--help"] if name is None else [name, "--help"])
        except SystemExit as exc:
            assert exc.code == 0, (name, exc.code)
    assert "usage: cdpr" in out.getvalue(), name
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("numpy", "scipy", "sympy", "tqdm")
               or m in ("cdprlib.robot", "cdprlib.calibration", "cdprlib.io.irma", "cdprlib.io.logs"))
print(len(names), heavy)
"""


def test_help_imports_neither_numpy_nor_the_library():
    """`cdpr --help` and `cdpr SUBCOMMAND --help` in a fresh process: no numpy, scipy, sympy, no numerics."""
    proc = subprocess.run([sys.executable, "-c", HELP_PROBE], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["10", "[]"], proc.stdout  # the command and its 9 subcommands


def test_the_command_runs_as_a_module():
    for module in ("cdprlib", "cdprlib.cli"):
        proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True)
        assert proc.returncode == 0 and proc.stdout.startswith("usage: cdpr"), proc.stderr


def test_the_parser_states_the_library_choices_and_defaults():
    """The help's copies of the library's choices (literals, so that the parser needs no numpy) are the library's."""
    import importlib
    import inspect

    from cdprlib.cli.parser import LIBRARY_CHOICES

    for where, value in LIBRARY_CHOICES.items():
        module, _, name = where.partition(":")
        mod = importlib.import_module(module)
        if name.endswith(")"):
            func, _, arg = name[:-1].partition("(")
            actual = inspect.signature(getattr(mod, func)).parameters[arg].default
        else:
            actual = getattr(mod, name)
        assert actual == value, f"{where} is {actual!r}, the parser says {value!r}"


def test_calibrate_leaves_the_guess_to_the_library(capsys, tmp_path, monkeypatch):
    """`--guess` is passed as given (None when absent) and what was used is reported from the result."""
    import cdprlib.calibration

    log = tmp_path / "log.csv"
    assert main(["simulate", "--robot", str(PAPER_ROBOT), "--T0", "40", "40", "40", "--Tm", "80", "80", "80",
                 "--lambda", "12", "--starts", "50", "--out", str(log)]) == 0
    calls = []
    real = cdprlib.calibration.calibrate

    def spy(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(cdprlib.calibration, "calibrate", spy)
    capsys.readouterr()
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(log), "--starts", "50",
                         "--json")
    assert code == 0 and calls[-1]["guess"] is None and calls[-1]["guess_T0"] is None
    assert json.loads(out)["guess"] == "eq29"
    assert re.search(r"initial guess \(Eq\. 29\) by continuation over the log's set-points, [0-9.]+ ms", err)
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(log), "--guess", "search",
                         "--starts", "4", "--seed", "3", "--json")
    assert code == 0 and calls[-1]["guess"] == "search" and json.loads(out)["search"]["starts"] == 4
    assert "initial guess by a search over 4 start poses (seed 3; no tension used)" in err
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(log), "--guess-T0",
                         "46.6", "23.9", "32.6", "--starts", "50", "--json")
    assert code == 0 and calls[-1]["guess_T0"].tolist() == [46.6, 23.9, 32.6]
    assert "by continuation from guess T0 = [46.6, 23.9, 32.6] N" in err


@pytest.fixture(scope="module")
def noisy_log_file(tmp_path_factory):
    """A simulated lambda = 12 log of the paper robot with encoder noise, as a file."""
    from cdprlib import load_robot, simulate_acquisition
    from cdprlib.io.logs import write_log
    from cdprlib.noise import MeasurementModel
    from conftest import T0, TM
    robot = load_robot(PAPER_ROBOT)
    acq = simulate_acquisition(robot, T0, TM, 12, model=MeasurementModel(dl_std=1e-4, dsigma_std=1e-3), seed=3)
    path = tmp_path_factory.mktemp("noisy") / "log.csv"
    write_log(acq.to_log(), path)
    return path


def test_calibrate_leaves_sets_out_and_says_which(capsys, noisy_log_file):
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(noisy_log_file),
                         "--exclude", "7", "3", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["excluded"] == [7, 3] and doc["set_numbers"] == [1, 2, 4, 5, 6, 8, 9, 10, 11, 12]
    assert len(doc["poses"]) == 10 and "left out" in err
    full = json.loads(run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(noisy_log_file),
                          "--json")[1])
    assert full["excluded"] == [] and full["set_numbers"] is None and len(full["poses"]) == 12
    # the fit without sets 3 and 7 has the other sets' poses
    np.testing.assert_allclose(doc["poses"][0], full["poses"][0], atol=5e-3)
    for bad in (["0"], ["13"], ["2", "2"]):
        code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(noisy_log_file),
                             "--exclude", *bad, "--json")
        assert code == 2 and out == "" and "error:" in err, bad


def test_calibrate_sigma_equilibrium_weights_the_equilibrium_rows(capsys, noisy_log_file):
    base = ["calibrate", "--robot", str(PAPER_ROBOT), "--log", str(noisy_log_file), "--json"]
    noise = ["--sigma-length", "1e-4", "--sigma-swivel", "1e-3"]
    default = json.loads(run(capsys, *base, *noise)[1])
    same = json.loads(run(capsys, *base, *noise, "--sigma-equilibrium", "1e-3")[1])
    assert same["p0"] == default["p0"]  # the stated default
    loose = json.loads(run(capsys, *base, *noise, "--sigma-equilibrium", "10")[1])
    assert loose["success"] and loose["p0"] != default["p0"]
    assert loose["residual_rms"]["equilibrium"] > 10 * default["residual_rms"]["equilibrium"]
    code, out, err = run(capsys, *base, "--sigma-equilibrium", "1e-3")  # no declared noise: refused
    assert code == 2 and out == "" and "declare the noise" in err


@pytest.mark.parametrize("value", ["1e300", "1e-300", "5e3"])
def test_calibrate_refuses_a_declared_noise_no_sensor_has(capsys, noisy_log_file, value):
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(noisy_log_file),
                         "--sigma-length", value, "--sigma-swivel", "1e-3", "--json")
    assert code == 2 and out == "" and "outside 1e-12 .. 1000" in err, err


def test_an_overflow_or_memory_error_is_exit_2_without_a_traceback(capsys, monkeypatch):
    import cdprlib.cli.model as model
    for exc in (OverflowError("math range error"), MemoryError()):
        def boom(args, exc=exc):
            raise exc
        monkeypatch.setattr(model, "cmd_ik", boom)
        monkeypatch.setattr("cdprlib.cli.parser.cmd_ik", boom)
        code, out, err = run(capsys, "ik", "--robot", str(PAPER_ROBOT), "--pose", *P0)
        assert code == 2 and out == "" and err.startswith("cdpr: error:") and "Traceback" not in err, err


def test_a_search_that_finds_nothing_exits_1_with_json(capsys, noisy_log_file, monkeypatch):
    """No start of the tension-free search converges: no answer (exit 1, JSON with success
    false and the reason), not bad input (exit 2)."""
    import importlib

    from cdprlib.calibration import SearchError
    cal = importlib.import_module("cdprlib.calibration.calibrate")  # the module (the package's name is the function)

    def nothing(*args, **kwargs):
        raise SearchError("guess='search': none of the 32 starts (seed 0) converged")
    monkeypatch.setattr(cal, "search_guess", nothing)
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(noisy_log_file),
                         "--guess", "search", "--json")
    assert code == 1, err
    doc = json.loads(out)
    assert doc["success"] is False and "none of the 32 starts" in doc["message"] and doc["p0"] is None


def test_calibrate_says_when_accelerometer_data_or_its_noise_go_unused(capsys, tmp_path):
    """A log with swivel, length and accelerometer columns: by default the accelerometer is
    not in the fit, and --sigma-acc then weights nothing; both are said, not silently dropped."""
    from cdprlib import load_robot, simulate_acquisition
    from cdprlib.acquisition import sensor_log
    from cdprlib.io.logs import write_log
    from conftest import T0, TM
    robot = load_robot(PAPER_ROBOT)
    acq = simulate_acquisition(robot, T0, TM, 12)
    path = tmp_path / "acc.csv"
    write_log(sensor_log(acq, robot, sensors=("swivel", "length", "accelerometer")), path)
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path),
                         "--sigma-length", "1e-4", "--sigma-swivel", "1e-3", "--sigma-acc", "0.01", "--json")
    assert code == 0, err
    assert "accelerometer columns (acc_x, acc_y, acc_z) are not used" in err
    assert "--sensors swivel,length,accelerometer" in err and "--sigma-acc is not used" in err
    code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path),
                         "--sensors", "swivel,length,accelerometer", "--json")
    assert code == 0 and "not used" not in err, err


def test_the_exit_status_is_the_contract_of_the_checks(capsys, tmp_path):
    """0: every check passed; 3: an answer whose residuals the noise does not explain (one winch
    1.5 % short, one swivel sign flipped: they exited 0, 10 mm and 745 mm off); 1: no answer;
    checks_failed names the checks in the JSON whatever the status."""
    from cdprlib import load_robot, simulate_acquisition
    from cdprlib.io.logs import MeasurementLog, write_log
    from cdprlib.noise import MeasurementModel
    from conftest import T0, TM
    robot = load_robot(PAPER_ROBOT)
    acq = simulate_acquisition(robot, T0, TM, 60, model=MeasurementModel(dl_std=1e-4, dsigma_std=1e-3), seed=5)
    log = acq.to_log()
    cases = {"clean": (log.dl, log.dsigma, 0, []),
             "winch short": (log.dl * np.array([1, 0.985, 1]), log.dsigma, 3, ["inconsistent"]),
             "swivel flipped": (log.dl, log.dsigma * np.array([1, -1, 1]), 3, ["inconsistent"]),
             "dead encoder": (log.dl * np.array([1, 0, 1]), log.dsigma, 1, None)}
    for name, (dl, ds, expect, failed) in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.csv"
        write_log(MeasurementLog(T=log.T, dl=dl, dsigma=ds), path)
        code, out, err = run(capsys, "calibrate", "--robot", str(PAPER_ROBOT), "--log", str(path), "--json")
        doc = json.loads(out)
        assert code == expect, (name, code, doc["checks_failed"], err)
        if failed is not None:
            assert doc["checks_failed"] == failed, name
        else:
            assert doc["success"] is False and doc["answered"] is False and doc["checks_failed"], name
            assert doc["p0"] is None, name
        assert doc["success"] is (code == 0) and doc["answered"] is (code in (0, 3)), name  # the contract
        if code == 3:
            assert doc["p0"] is not None and "NOT CONSISTENT" in err, name
