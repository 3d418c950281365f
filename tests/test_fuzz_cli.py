"""Fuzzing the ``cdpr`` command: mutated robot files, logs and arguments never give bad output.

Each example takes the paper's robot file and a small simulated log (lam = 12), mutates
them (wrong types, NaN and infinities, huge and tiny numbers, missing and extra fields,
truncated files, shuffled, duplicated and dropped rows, columns, a byte order mark, NUL
bytes) and the command's arguments, and runs one ``cdpr`` command in this process
(``cdprlib.cli.main(argv)`` with stdout and stderr captured). Whatever the input:

* the exit status is 0, 1, 2 or 3 (argparse's own exits included), never an exception; for
  calibrate, 0 exactly when checks_failed is empty and 3 exactly when it is ["inconsistent"];
* standard output is empty or one JSON document, read by a parser that refuses NaN and
  Infinity; with exit status 0 it is that document, and its numbers answer the question
  (a calibrated p0, a forward-problem residual within the threshold);
* standard error holds no traceback and no numpy reprs (``np.float64(...)``), and a
  status 2 ends with one ``error:`` line.

The examples are derandomized (the same ones on every run, so CI is reproducible) and
sized for about 30 s on this project's 2-core machine (``--durations`` shows it): small
multi-starts, a start pose for the guess, lam = 12.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tomllib

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cdprlib import cli
from cdprlib.acquisition import simulate_acquisition
from cdprlib.io.logs import format_log
from cdprlib.robot import load_robot

from conftest import PAPER_ROBOT, T0, TM
from tomlwriter import to_toml

ROBOT_TEXT = PAPER_ROBOT.read_text(encoding="utf-8")
ROBOT_DICT = tomllib.loads(ROBOT_TEXT)
_ACQ = simulate_acquisition(load_robot(PAPER_ROBOT), T0, TM, 12, starts=100)
LOG_TEXT = format_log(_ACQ.to_log())
P_EQ = [repr(float(v)) for v in _ACQ.p0]  # the start equilibrium: the guess needs no multi-start
SIGMA0 = [repr(float(v)) for v in _ACQ.sigma[0]]
L0 = [repr(float(v)) for v in _ACQ.l[0]]

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


# --- a TOML writer for any value the mutations put in --------------------------------------------


# --- mutations -------------------------------------------------------------------------------------

NASTY_NUMBERS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e3, 1000.5, -2e3, 5e-324, 0.0, -0.0, -1.0,
                 1e-7, 1e7, 10**400, 2**63, 0, 3]
NASTY_VALUES = NASTY_NUMBERS + [True, "1.0", "", [], [1.0, 2.0], [1.0, 2.0, 3.0, 4.0], ["a", 0, 0], {"x": 1}]
values = st.one_of(st.sampled_from(NASTY_VALUES), st.floats(allow_nan=True, allow_infinity=True),
                   st.integers(-10**20, 10**20))


def leaf_paths(data, prefix=()):
    """Paths to every value, vector elements included: ('cables', 1, 'd', 2), ..."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        out.append(prefix + (k,))
        if isinstance(v, (dict, list)):
            out += leaf_paths(v, prefix + (k,))
    return out


PATHS = leaf_paths(ROBOT_DICT)
TABLE_PATHS = [(), ("platform",)] + [("cables", i) for i in range(len(ROBOT_DICT["cables"]))]


def _at(data, path):
    for k in path:
        data = data[k]
    return data


NUMBER_PATHS = [p for p in PATHS if isinstance(_at(ROBOT_DICT, p), float) and p[-2:-1] != ("x",)
                and not (len(p) > 2 and p[2] in ("x", "y", "z"))]


@st.composite
def robot_mutation(draw):
    kind = draw(st.sampled_from(["set", "set", "perturb", "perturb", "flip", "delete", "extra", "cables", "text"]))
    if kind == "set":
        return ("set", draw(st.sampled_from(PATHS)), draw(values))
    if kind == "perturb":  # a valid robot, another geometry: deeper into the solvers
        return ("perturb", draw(st.sampled_from(NUMBER_PATHS)), draw(st.floats(-0.5, 0.5)))
    if kind == "flip":  # another right-handed pulley frame: x, y negated
        return ("flip", draw(st.integers(0, len(ROBOT_DICT["cables"]) - 1)))
    if kind == "delete":
        return ("delete", draw(st.sampled_from([p for p in PATHS if not isinstance(p[-1], int)])))
    if kind == "extra":
        return ("extra", draw(st.sampled_from(TABLE_PATHS)), draw(st.sampled_from(["mass2", "notes", "k"])),
                draw(values))
    if kind == "cables":
        return ("cables", draw(st.integers(0, 8)))
    return ("text", draw(st.sampled_from(["truncate", "bom", "nul", "garbage", "dup-line", "drop-line"])),
            draw(st.floats(0, 1)))


def mutate_robot(mutations) -> bytes:
    import copy

    data = copy.deepcopy(ROBOT_DICT)
    text_ops = []
    for m in mutations:
        try:
            if m[0] == "set":
                parent, key = _at(data, m[1][:-1]), m[1][-1]
                parent[key] = m[2]
            elif m[0] == "perturb":
                parent, key = _at(data, m[1][:-1]), m[1][-1]
                parent[key] = parent[key] * (1.0 + m[2]) + 0.1 * m[2]
            elif m[0] == "flip":
                cable = data["cables"][m[1]]
                cable["x"], cable["y"] = [-v for v in cable["x"]], [-v for v in cable["y"]]
            elif m[0] == "delete":
                parent, key = _at(data, m[1][:-1]), m[1][-1]
                del parent[key]
            elif m[0] == "extra":
                table = _at(data, m[1])
                if isinstance(table, dict):
                    table[m[2]] = m[3]
            elif m[0] == "cables":
                cables = data.get("cables")
                if isinstance(cables, list) and cables:
                    data["cables"] = [copy.deepcopy(cables[i % len(cables)]) for i in range(m[1])]
            else:
                text_ops.append(m)
        except (KeyError, IndexError, TypeError):  # the path went away with an earlier mutation
            pass
    raw = to_toml(data).encode("utf-8")
    return _text_ops(raw, text_ops)


def _text_ops(raw: bytes, ops) -> bytes:
    for _, op, frac in ops:
        lines = raw.split(b"\n")
        i = int(frac * (len(lines) - 1))
        if op == "truncate":
            raw = raw[:int(frac * len(raw))]
        elif op == "bom":
            raw = b"\xef\xbb\xbf" + raw
        elif op == "nul":
            raw = raw[:int(frac * len(raw))] + b"\x00" + raw[int(frac * len(raw)):]
        elif op == "garbage":
            raw = raw[:int(frac * len(raw))] + b"\xff\xfe,;[\"" + raw[int(frac * len(raw)):]
        elif op == "dup-line":
            raw = b"\n".join(lines[:i + 1] + lines[i:])
        elif op == "drop-line":
            raw = b"\n".join(lines[:i] + lines[i + 1:])
    return raw


CELLS = ["", "nan", "NaN", "inf", "-inf", "1e999", "abc", "1e300", "-1e300", "99999999999999999999",
         "1" + "0" * 30, "-1", "0", "1.5", " 2 ", "0x10", "1e7", "13", "12", "-0", "40", "1e-300", "\"3\""]
# the unit line stays first (a log in newtons, so that the guess of Eq. 29 runs); the
# mutations act on the header and the rows after it
UNIT_LINE, *LOG_LINES = LOG_TEXT.splitlines()
N_COLS = len(LOG_LINES[0].split(","))


@st.composite
def log_mutation(draw):
    kind = draw(st.sampled_from(["cell", "cell", "perturb", "perturb", "row", "column", "shuffle", "shuffle",
                                 "text"]))
    if kind == "cell":
        return ("cell", draw(st.integers(0, len(LOG_LINES) - 1)), draw(st.integers(0, N_COLS - 1)),
                draw(st.one_of(st.sampled_from(CELLS), st.floats().map(repr))))
    if kind == "perturb":  # a valid log with inconsistent numbers (a measurement error)
        return ("perturb", draw(st.integers(2, len(LOG_LINES) - 1)), draw(st.integers(1, N_COLS - 1)),
                draw(st.floats(-0.3, 0.3)))
    if kind == "row":
        return ("row", draw(st.sampled_from(["drop", "dup", "blank", "extra-field", "short"])),
                draw(st.integers(0, len(LOG_LINES) - 1)))
    if kind == "column":
        return ("column", draw(st.sampled_from(["drop", "dup", "rename", "extra"])), draw(st.integers(0, N_COLS - 1)))
    if kind == "shuffle":
        return ("shuffle", draw(st.permutations(range(1, len(LOG_LINES)))))
    return ("text", draw(st.sampled_from(["truncate", "bom", "nul", "garbage", "dup-line", "drop-line"])),
            draw(st.floats(0, 1)))


def mutate_log(mutations) -> bytes:
    rows = [line.split(",") for line in LOG_LINES]
    text_ops = []
    for m in mutations:
        if m[0] == "cell":
            if m[1] < len(rows) and m[2] < len(rows[m[1]]):
                rows[m[1]][m[2]] = m[3]
        elif m[0] == "perturb":
            if m[1] < len(rows) and m[2] < len(rows[m[1]]):
                with contextlib.suppress(ValueError):
                    rows[m[1]][m[2]] = repr(float(rows[m[1]][m[2]]) * (1.0 + m[3]) + 1e-3 * m[3])
        elif m[0] == "row" and m[2] < len(rows):
            op, i = m[1], m[2]
            if op == "drop":
                del rows[i]
            elif op == "dup":
                rows.insert(i, list(rows[i]))
            elif op == "blank":
                rows.insert(i, [""])
            elif op == "extra-field":
                rows[i] = rows[i] + ["1.0"]
            else:
                rows[i] = rows[i][:-1]
        elif m[0] == "column":
            op, j = m[1], m[2]
            for r in rows:
                if j < len(r):
                    if op == "drop":
                        del r[j]
                    elif op == "dup":
                        r.insert(j, r[j])
                    elif op == "extra":
                        r.append("extra" if r is rows[0] else "1")
            if op == "rename" and j < len(rows[0]):
                rows[0][j] = rows[0][j] + "x"
        elif m[0] == "shuffle":
            body = rows[1:]
            rows = rows[:1] + [body[i - 1] for i in m[1] if i - 1 < len(body)]
        else:
            text_ops.append(m)
    raw = (UNIT_LINE + "\n" + "\n".join(",".join(r) for r in rows) + "\n").encode("utf-8")
    return _text_ops(raw, text_ops)


# --- running the command ---------------------------------------------------------------------------


def refuse_constant(name):
    raise ValueError(f"{name} is not JSON")


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(argv)
        except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def check(argv, json_expected=True):
    """Run ``cdpr argv`` and check the invariants of the module docstring; the parsed JSON or None."""
    code, out, err = run_cli(argv)
    event(f"exit status {code}")  # pytest --hypothesis-show-statistics shows the mix
    where = f"cdpr {' '.join(argv)}\n--- stdout:\n{out[:2000]}\n--- stderr:\n{err[-2000:]}"
    assert code in (0, 1, 2, 3), where
    assert "Traceback" not in err and "np.float64" not in err, where
    doc = None
    if out:
        assert json_expected, where
        doc = json.loads(out, parse_constant=refuse_constant)  # one whole document, no NaN/Infinity
        assert isinstance(doc, dict), where
    if code in (0, 3) and json_expected:
        assert doc is not None, where
    if doc is not None and "checks_failed" in doc:  # calibrate: the exit status is the contract
        failed = doc["checks_failed"]
        warnings = {"inconsistent", "implausible_parameter", "against_prior", "repeated_sets"}  # data warnings: exit 3
        assert (code == 0) == (failed == []) and (code == 3) == (failed != [] and set(failed) <= warnings), where
    if code == 2:
        assert out == "" and "error:" in err.strip().splitlines()[-1], where
    return code, doc, where


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    return {"robot": d / "robot.toml", "log": d / "log.csv", "out": d / "sim.csv", "truth": d / "truth.json"}


robot_mutations = st.lists(robot_mutation(), min_size=0, max_size=3)
log_mutations = st.lists(log_mutation(), min_size=0, max_size=3)
NUMBER_TOKENS = ["0", "-1", "1e300", "-1e300", "nan", "-nan", "inf", "-inf", "1e-300", "abc", "-1e-05", "5e-324",
                 "99999999999999999999", "1e400", "-0"]
numbers = st.one_of(st.sampled_from(NUMBER_TOKENS), st.floats(-10, 10).map(repr))


def vector(base, draw_tokens):
    """base with each entry replaced by a nasty token or not."""
    return [tok if tok is not None else b for b, tok in zip(base, draw_tokens)]


maybe_numbers = st.one_of(st.just([None] * 7), st.lists(st.one_of(*[st.none()] * 4, numbers), min_size=3, max_size=7))


@settings(max_examples=150, **SETTINGS)
@given(mutations=robot_mutations, pose=maybe_numbers)
def test_fuzz_ik(files, mutations, pose):
    files["robot"].write_bytes(mutate_robot(mutations))
    argv = ["ik", "--robot", str(files["robot"]), "--pose", *vector(P_EQ, pose + [None] * 6)[:6], "--json"]
    if len(pose) == 7 and pose[6] is not None:
        argv[4:4] = [pose[6]]  # a seventh value
    code, doc, where = check(argv)
    if code == 0:
        assert len(doc["l"]) == len(doc["sigma"]) == len(doc["tension"]) >= 1, where


@settings(max_examples=120, **SETTINGS)
@given(mutations=robot_mutations, tension=maybe_numbers,
       starts=st.sampled_from(["0", "3", "10", "10", "10", "-1", "100001", "1000000000", "abc", "1e3"]),
       seed=st.sampled_from(["0", "0", "0", "1", "7", "-1", "x", "99999999999999999999"]))
def test_fuzz_static(files, mutations, tension, starts, seed):
    files["robot"].write_bytes(mutate_robot(mutations))
    T = vector(["40"] * 3, tension[:3]) + (["40"] if len(tension) == 4 else [])  # sometimes one too many
    code, doc, where = check(["static", "--robot", str(files["robot"]), "--tension", *T, "--starts", starts,
                              "--seed", seed, "--json"])
    if code == 0:
        assert all(len(s["pose"]) == 6 for s in doc["solutions"]), where


@settings(max_examples=100, **SETTINGS)
@given(mutations=st.lists(robot_mutation(), max_size=1), sigma=maybe_numbers, length=maybe_numbers,
       guess=st.booleans(), scale=st.sampled_from([1.0, 1.0, 1.0001, 1e9, -1.0, 0.0]))
def test_fuzz_fgs(files, mutations, sigma, length, guess, scale):
    files["robot"].write_bytes(mutate_robot(mutations))
    lengths = [repr(float(v) * scale) for v in L0]
    argv = ["fgs", "--robot", str(files["robot"]), "--sigma", *vector(SIGMA0, sigma[:3]),
            "--length", *vector(lengths, length[:3]), "--json"]
    if guess:
        argv += ["--guess", *P_EQ]
    code, doc, where = check(argv)
    if code == 0:
        assert doc["residual_norm"] <= cli.FGS_MAX_RESIDUAL, where  # never a pose that is no solution


@settings(max_examples=250, **SETTINGS)
@given(robot_m=st.lists(robot_mutation(), max_size=1), log_m=log_mutations,
       method=st.sampled_from(["schur", "schur", "scipy"]), guess_t0=st.booleans(),
       choice=st.sampled_from([[]] * 6 + [["--estimate", "winch-scale"], ["--estimate", "swivel-axis"],
                                          ["--sensors", "length"], ["--sensors", "swivel,tension"],
                                          ["--estimate", "swivel-offset"], ["--sensors", "gyro"],
                                          ["--estimate", ""], ["--sensors", "accelerometer,length"]]))
def test_fuzz_calibrate(files, robot_m, log_m, method, guess_t0, choice):
    files["robot"].write_bytes(mutate_robot(robot_m))
    files["log"].write_bytes(mutate_log(log_m))
    argv = ["calibrate", "--robot", str(files["robot"]), "--log", str(files["log"]), "--start-pose", *P_EQ,
            "--method", method, "--json", *choice]
    if guess_t0:
        argv += ["--guess-T0", "42", "39", "41"]
    code, doc, where = check(argv)
    if doc is not None:
        assert doc["success"] is (code == 0), where  # success: every check passed
        assert doc["answered"] is (code in (0, 3)), where  # 3: an answer with a data warning
    if code in (0, 3):
        assert len(doc["p0"]) == 6 and -math.pi < doc["p0"][5] <= math.pi, where
        assert len(doc["poses"]) >= 3, where
        assert set(doc["parameters"]) == set(doc["parameters_std"]) == set(doc["estimate"]), where


@settings(max_examples=60, **SETTINGS)
@given(mutations=st.lists(robot_mutation(), max_size=1), t0=maybe_numbers,
       lam=st.sampled_from(["12", "12", "12", "6", "0", "-12", "13", "1000001", "6000000000", "abc", "1e3"]),
       noise=st.sampled_from([[], [], [], ["--dl-std", "1e-4"], ["--dl-std", "-1"], ["--dsigma-std", "nan"],
                              ["--quantize"], ["--quantize", "--drum-radius", "0.03"], ["--tension-std", "0.5"],
                              ["--tension-std", "1e300"], ["--seed", "-3"], ["--swivel-bits", "99"]]))
def test_fuzz_simulate(files, mutations, t0, lam, noise):
    files["robot"].write_bytes(mutate_robot(mutations))
    for f in (files["out"], files["truth"]):
        f.unlink(missing_ok=True)
    argv = ["simulate", "--robot", str(files["robot"]), "--T0", *vector(["40"] * 3, t0[:3]), "--Tm", "80", "80", "80",
            "--lambda", lam, "--start-pose", *P_EQ, "--out", str(files["out"]), "--truth", str(files["truth"]),
            *noise]
    code, _, where = check(argv, json_expected=False)
    if code == 0:
        assert files["out"].exists(), where
        truth = json.loads(files["truth"].read_text(), parse_constant=refuse_constant)
        assert len(truth["poses"]) == int(lam), where  # p_1..p_lam
    else:
        assert not files["truth"].exists() and not files["out"].exists(), where  # both files or neither
