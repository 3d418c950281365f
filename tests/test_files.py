"""The writers of cdprlib.io.files: killed at any moment, a file is the old one or the complete new one;
two files are written both or neither, and two writers of the same pair never mix them."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

from conftest import PAPER_ROBOT

ROOT = pathlib.Path(__file__).resolve().parents[1]

WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from cdprlib.io.logs import MeasurementLog, write_log
    from cdprlib.robot import load_robot, save_robot

    kind, path, robot_path = sys.argv[1:4]
    rng = np.random.default_rng(0)
    if kind == "log":  # two big logs, written in turn, forever
        inc = [np.vstack([np.zeros((1, 3)), rng.normal(size=(20000, 3))]) for _ in range(4)]
        logs = [MeasurementLog(T=rng.uniform(30, 80, (20001, 3)), dl=inc[2 * i], dsigma=inc[2 * i + 1])
                for i in range(2)]
        write = lambda i: write_log(logs[i], path)
    else:
        robot = load_robot(robot_path)
        write = lambda i: save_robot(robot, path)
    write(0)
    print("ready", flush=True)
    i = 1
    while True:
        write(i % 2)
        i += 1
""")


@pytest.mark.parametrize("kind", ["log", "robot"])
def test_a_writer_killed_at_any_moment_leaves_the_old_file_or_the_new_one(tmp_path, kind):
    """SIGKILL a process that writes a file again and again: the file is always a complete one."""
    path = tmp_path / ("log.csv" if kind == "log" else "robot.toml")
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    from cdprlib.io.logs import read_log
    from cdprlib.robot import load_robot

    rng = np.random.default_rng(1)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    for _ in range(4):
        proc = subprocess.Popen([sys.executable, str(script), kind, str(path), str(PAPER_ROBOT)],
                                stdout=subprocess.PIPE, text=True, cwd=ROOT, env=env)
        try:
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(rng.uniform(0.0, 0.4))
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            proc.stdout.close()
        if kind == "log":
            assert read_log(path).lam == 20000  # complete: every row
        else:
            assert load_robot(path).n == 3
        for tmp in tmp_path.glob(".tmp-*"):  # a killed writer may leave its temporary file
            tmp.unlink()


def test_two_writers_of_the_same_pair_never_mix_their_files(tmp_path, monkeypatch):
    """atomic_write_texts renames its files under a lock: a second writer that comes between
    the first writer's two renames waits, so the pair on disk is always one writer's."""
    from cdprlib.io import files

    a, b = tmp_path / "log.csv", tmp_path / "truth.json"
    rename = os.replace
    between = threading.Event()

    def slow_rename(src, dst):
        rename(src, dst)
        if threading.current_thread().name == "first" and pathlib.Path(dst) == a:
            between.set()
            time.sleep(0.5)  # the second writer tries to write both files now

    monkeypatch.setattr(os, "replace", slow_rename)
    first = threading.Thread(target=files.atomic_write_texts, args=([(a, "log 1"), (b, "truth 1")],), name="first")
    first.start()
    assert between.wait(10)
    files.atomic_write_texts([(a, "log 2"), (b, "truth 2")])
    first.join()
    assert (a.read_text(), b.read_text()) in {("log 1", "truth 1"), ("log 2", "truth 2")}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv", "truth.json"]


def test_atomic_writes_follow_links_keep_permissions_and_name_the_file_on_error(tmp_path):
    from cdprlib.io.files import atomic_write_text, atomic_write_texts, temporary_name

    target = tmp_path / "real.csv"
    target.write_text("old\n")
    target.chmod(0o640)
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    atomic_write_text(link, "new\n")
    assert link.is_symlink() and target.read_text() == "new\n"
    assert target.stat().st_mode & 0o777 == 0o640
    with pytest.raises(FileNotFoundError, match="missing/x.csv"):
        atomic_write_text(tmp_path / "missing" / "x.csv", "x", make_parents=False)
    with pytest.raises(FileNotFoundError, match="missing/y.json"):  # the first file is not written either
        atomic_write_texts([(tmp_path / "first.csv", "1"), (tmp_path / "missing" / "y.json", "2")],
                           make_parents=False)
    assert not (tmp_path / "first.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]
    assert temporary_name(target) != temporary_name(target)  # each writer its own temporary file
    assert temporary_name(target).name.startswith(f".tmp-real.csv-{os.getpid()}-")
