"""The command line: checks before work, one-line errors, conventional files.

The error paths run without any design computation (a synthesis fails the
test); one real ``reproduce`` of article-incomplete checks the files.
"""
import datetime
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fourdof_edu
from fourdof_edu import designs
from fourdof_edu.__main__ import main
from fourdof_edu.designs import Design

ROOT = Path(__file__).resolve().parents[1]
NAME = "article-incomplete"


@pytest.fixture
def no_synthesis(monkeypatch):
    def refuse(self, *args, **kwargs):
        raise AssertionError("a synthesis ran before the checks")
    monkeypatch.setattr(Design, "synthesize", refuse)


def run_module(*args, cwd, env=None):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", **(env or {}))
    return subprocess.run([sys.executable, "-m", "fourdof_edu", *args], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=300)


def one_line_error(err: str) -> str:
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert re.match(r"(fourdof-edu|python -m fourdof_edu): error: ", lines[0]), err
    return lines[0]


# ------------------------------------------------------------- help, version
def test_help_reads_no_design_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(designs, "DESIGN_DIR", tmp_path / "nothing-here")
    for args in (["--help"], ["reproduce", "--help"], ["list", "--help"]):
        assert main(args) == 0
        assert "usage:" in capsys.readouterr().out
    # what does need the files says where it looked, in one line
    with pytest.raises(FileNotFoundError, match="nothing-here"):
        designs.names()
    for args in (["list"], ["reproduce", NAME, "--out", str(tmp_path / "o")]):
        assert main(args) == 2
        assert "nothing-here" in one_line_error(capsys.readouterr().err)


def test_version(capsys, tmp_path):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.split()[-1] == fourdof_edu.__version__
    res = run_module("--version", cwd=tmp_path)
    assert res.returncode == 0 and res.stdout.split()[-1] == fourdof_edu.__version__


# ------------------------------------------------------------- bad arguments
def test_bad_output_folders_are_refused_before_any_work(tmp_path, capsys, no_synthesis):
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = [
        ([NAME, "--out", str(afile)], "is a file, not a folder"),
        ([NAME, "--out", str(afile / "sub")], "cannot write into the output folder"),
    ]
    if Path("/proc/self").is_dir():     # a folder nobody, not even root, can create in
        cases.append(([NAME, "--out", "/proc/fourdof-x"], "cannot write into"))
    for args, message in cases:
        assert main(["reproduce", *args]) == 2, args
        assert message in one_line_error(capsys.readouterr().err)
    assert afile.read_text() == "x"


def test_bad_names_are_refused_before_any_work(tmp_path, capsys, no_synthesis):
    out = tmp_path / "out"
    cases = [
        ([NAME, NAME], "given more than once"),
        (["nope"], "Unknown design 'nope'. Known designs: article-complete"),
        (["../designs/article-complete"], "not a path.*Known designs"),
        ([], "give design names or --all"),
        ([NAME, "--all"], "not both"),
    ]
    for args, message in cases:
        assert main(["reproduce", *args, "--out", str(out)]) == 2, args
        assert re.search(message, one_line_error(capsys.readouterr().err)), args
    # nothing was created for a command that was refused
    assert not out.exists()
    # argparse's own errors come back as the exit status too
    assert main(["reproduce", NAME]) == 2            # --out is required
    assert "--out" in capsys.readouterr().err
    assert main(["frobnicate"]) == 2


def test_a_folder_that_holds_files_needs_force(tmp_path, capsys, no_synthesis):
    out = tmp_path / "out"
    (out / NAME).mkdir(parents=True)
    (out / NAME / "summary.json").write_text("{}")
    assert main(["reproduce", NAME, "--out", str(out)]) == 2
    assert "--force" in one_line_error(capsys.readouterr().err)
    assert (out / NAME / "summary.json").read_text() == "{}"
    # with --force the checks pass and the work starts (here: the refusal)
    with pytest.raises(AssertionError, match="a synthesis ran"):
        main(["reproduce", NAME, "--out", str(out), "--force"])


def test_the_module_prints_one_line_and_exits_2(tmp_path):
    (tmp_path / "afile").write_text("x")
    res = run_module("reproduce", NAME, "--out", "afile", cwd=tmp_path)
    assert res.returncode == 2
    assert "is a file" in one_line_error(res.stderr)
    assert res.stdout == ""


# ------------------------------------------------------------- a real run
def floats(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from floats(v)
    elif isinstance(x, list):
        for v in x:
            yield from floats(v)
    elif isinstance(x, float):
        yield x


def test_reproduce_writes_conventional_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["reproduce", NAME, "--out", str(out)]) == 0
    log = capsys.readouterr().out
    folder = out / NAME
    on_disk = sorted(p.name for p in folder.iterdir())
    assert on_disk == sorted(["weights.png", "mu.png", "scenario.png", "simulation.png",
                              "implementation.png", "summary.json", "simulation.csv",
                              "simulation_reduced.csv", "simulation_sampled.csv"])
    for f in on_disk:
        assert (folder / f).stat().st_size > 0, f
    # the "wrote" line lists every file written, and only those
    wrote = [line for line in log.splitlines() if " wrote " in line]
    assert len(wrote) == 1
    assert sorted(wrote[0].split(": ", 1)[1].split(", ")) == on_disk
    assert "iteration 1" in log and "done: 1 design(s)" in log

    s = json.loads((folder / "summary.json").read_text())
    # provenance: versions read independently of the code under test
    prov = s["provenance"]
    assert prov["version"] == fourdof_edu.__version__
    assert prov["dependencies"]["numpy"] == np.__version__
    import control
    import scipy
    assert prov["dependencies"]["scipy"] == scipy.__version__
    assert prov["dependencies"]["control"] == control.__version__
    assert datetime.datetime.fromisoformat(prov["date"]).tzinfo is not None
    assert prov["command"] == f"fourdof-edu reproduce {NAME} --out {out}"
    # units: every CSV column, every physical quantity
    header = (folder / "simulation.csv").read_text().splitlines()[0].split(",")
    assert header == ["t_s", "r1", "r2", "f1", "y1", "y2", "u1", "u2", "a1", "a2"]
    assert s["units"]["simulation.csv"] == dict(zip(header, ["s"] + ["1"] * 9))
    assert s["units"]["mu_peak_frequency"] == "rad/s"
    assert s["units"]["alarm_metrics"]["detection_delay"] == "s"
    # no float noise: every number is exactly its 8-digit rounding
    for x in floats(s):
        assert x == float(f"{x:.8g}"), x
    # channels from 1: alarm k is column a_k, the fault is column f1
    ch = s["alarm_metrics"]["channels"]
    assert [c["channel"] for c in ch] == [1, 2]
    assert ch[0]["fault"] == 1 and ch[1]["fault"] is None
    assert s["alarm_metrics"]["fault_locations"] == [["actuator", 1]]
    data = np.loadtxt(folder / "simulation.csv", delimiter=",", skiprows=1)
    col = {h: data[:, i] for i, h in enumerate(header)}
    thr = s["threshold"]
    for c in ch:
        a = np.abs(col[f"a{c['channel']}"])
        for e in c["detections"] + c["false_alarms"] + c["reference_alarms"]:
            assert e["channel"] == c["channel"]
            k = int(np.argmin(np.abs(col["t_s"] - e["start"])))
            assert a[k] > thr and (k == 0 or a[k - 1] <= thr)
    assert ch[0]["detections"], "alarm 1 detects the actuator-1 fault (Figure 24)"
    # the peak reported for alarm 1 is the CSV's
    assert ch[0]["peak"] == pytest.approx(np.abs(col["a1"]).max(), rel=1e-7)
    # tracking (thesis 5.1): alarm 1 crosses its threshold but does not track
    # W_d f; recomputed from the CSV with scipy's lsim and numpy
    import scipy.signal
    from fourdof_edu.diagnosis import TRACKING_MIN_CORRELATION
    assert ch[0]["tracking_judged"] is True and ch[0]["tracking"] is False
    assert ch[1]["tracking_judged"] is False and ch[1]["correlation"] is None
    assert ch[1]["tracking"] is False
    W = designs.build(NAME).alarm_target
    _, ideal, _ = scipy.signal.lsim((W.A, W.B, W.C, W.D), col["f1"], col["t_s"])
    ideal = np.ravel(ideal)
    onset = col["t_s"][np.argmax(col["f1"] != 0)]
    inside = col["t_s"] >= onset - s["alarm_metrics"]["window"]   # the fault stays on
    x, y = col["a1"][inside], ideal[inside]
    assert ch[0]["relative_error"] == pytest.approx(
        np.linalg.norm(x - y) / np.linalg.norm(y), rel=1e-5)
    assert ch[0]["correlation"] == pytest.approx(np.corrcoef(x, y)[0, 1], abs=1e-5)
    assert s["alarm_metrics"]["tracking_criteria"]["min_correlation"] == TRACKING_MIN_CORRELATION
    assert s["units"]["alarm_metrics"]["correlation"] == "1"
    assert s["units"]["alarm_metrics"]["relative_error"] == "1"
    assert set(s["definitions"]) >= {"correlation", "relative_error",
                                     "sign_consistent", "tracking", "fault_window"}
    # the words, in summary.json and on the screen: a detection that does not
    # track never reads as a success
    assert "does not track" in s["alarm_verdicts"][0]
    printed = [line for line in log.splitlines() if "]   alarm 1 " in line]
    assert len(printed) == 1 and "does not track" in printed[0], printed
    sampled = [line for line in log.splitlines() if "sampled with noise: alarm" in line]
    assert len(sampled) == 2         # one line per alarm for the sampled run too
    assert s["implementation"]["sampled_alarm_verdicts"] == [
        line.split("sampled with noise: ", 1)[1] for line in sampled]
    assert "0 of 1 alarm tracks its fault" in log
    impl = s["implementation"]
    assert [c["channel"] for c in impl["sampled_alarm_metrics"]["channels"]] == [1, 2]
    assert impl["reduced_order"] <= s["controller_order"]
    best = s["dk"]["history"][s["dk"]["best_iteration"] - 1]
    assert s["controller_order"] == best["controller_order"]
    assert math.isfinite(s["mu_peak"]) and s["mu_peak"] == best["mu_peak"]
    # a second run into the same folder is refused without --force
    assert main(["reproduce", NAME, "--out", str(out)]) == 2
    assert "--force" in one_line_error(capsys.readouterr().err)


def test_a_design_that_cannot_be_synthesised_is_one_line_and_leaves_no_folder(
        tmp_path, capsys, monkeypatch):
    # the checks pass, then the synthesis fails (here forced): the user gets
    # the design's name and the reason in one line, exit status 1, and no
    # empty output folder
    from fourdof_edu.hinf import SynthesisError

    def fails(self, *args, **kwargs):
        raise SynthesisError("No verified controller: every design level failed")
    monkeypatch.setattr(Design, "synthesize", fails)
    out = tmp_path / "out"
    assert main(["reproduce", NAME, "--out", str(out)]) == 1
    line = one_line_error(capsys.readouterr().err)
    assert NAME in line and "SynthesisError" in line and "No verified controller" in line
    assert not (out / NAME).exists()


# ------------------------------------------------------------- --jobs
@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5", "", "2_0", " 2", "2 ",
                                   "\u0662", "+2"])
def test_a_bad_jobs_value_is_refused_before_any_work(value, tmp_path, capsys, no_synthesis):
    out = tmp_path / "out"
    # --jobs is checked first: before the names, the design files and --out
    for names in ([NAME, "pendulum-input"], ["nope"]):
        assert main(["reproduce", *names, "--out", str(out), "--jobs", value]) == 2
        line = one_line_error(capsys.readouterr().err)
        assert f"--jobs should be a whole number of worker processes, 1 or more, " \
               f"but got {value!r}" in line, line
        assert "--jobs 1" in line          # what to do instead
    assert not out.exists()


def test_the_default_jobs_are_the_cpus_at_most_one_per_design():
    from fourdof_edu.__main__ import _jobs, available_cpus
    cpus = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
            else os.cpu_count())
    assert available_cpus() == cpus
    assert _jobs(None, 17) == min(cpus, 17)
    assert _jobs(None, 1) == 1 and _jobs("8", 3) == 3 and _jobs("1", 17) == 1
    assert _jobs("02", 17) == 2


def _without_times(summary: dict) -> dict:
    """summary.json without what may differ between two runs: times, date, command."""
    s = dict(summary)
    s.pop("run_time")
    s["provenance"] = {k: v for k, v in s["provenance"].items()
                       if k not in ("date", "command")}
    s["dk"] = dict(s["dk"], history=[{k: v for k, v in h.items() if k != "seconds"}
                                     for h in s["dk"]["history"]])
    return s


def _blocks(stdout: str) -> list[str]:
    """The designs' names in the order their lines appear, one per run of lines."""
    names = [m.group(1) for m in re.finditer(r"^\[([^\]]+)\]", stdout, re.M)]
    return [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]


@pytest.mark.slow
def test_parallel_and_serial_runs_write_the_same_files(tmp_path):
    # two small designs computed (no cache) one after another in one process,
    # then on two worker processes: the same folders, the same numbers
    two = [NAME, "pendulum-input"]
    env = {"FOURDOF_EDU_CACHE": "off"}
    runs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}"
        res = run_module("reproduce", *two, "--out", str(out), "--jobs", jobs,
                         cwd=tmp_path, env=env)
        assert res.returncode == 0, res.stderr
        assert res.stderr == ""
        runs[jobs] = (out, res.stdout)
    serial, parallel = runs["1"][1], runs["2"][1]
    assert "processes" not in serial            # --jobs 1: as before
    first = parallel.splitlines()[0]
    assert first.startswith("reproducing 2 designs on 2 processes"), first
    # each design's lines are one block, never interleaved with the other's
    assert sorted(_blocks(parallel)) == sorted(two) and _blocks(serial) == two
    for text in (serial, parallel):
        assert text.splitlines()[-1].startswith("done: 2 design(s)")
    def lines_of(n, text, folder):
        # the same lines but for the run time and the output folder
        return [re.sub(r"\(\d+\.\d s\)$", "(time)", x).replace(str(folder), "OUT")
                for x in text.splitlines() if x.startswith(f"[{n}]")]
    for n in two:
        assert lines_of(n, parallel, runs["2"][0]) == lines_of(n, serial, runs["1"][0])
        a, b = runs["1"][0] / n, runs["2"][0] / n
        files = sorted(p.name for p in a.iterdir())
        assert files == sorted(p.name for p in b.iterdir()) and len(files) == 9
        for f in files:
            if f == "summary.json":
                sa, sb = (json.loads((x / f).read_text()) for x in (a, b))
                assert _without_times(sa) == _without_times(sb), n
                assert sb["provenance"]["command"] == (
                    f"python -m fourdof_edu reproduce {' '.join(two)} --out "
                    f"{runs['2'][0]} --jobs 2")
            else:       # CSV and PNG: byte for byte
                assert (a / f).read_bytes() == (b / f).read_bytes(), (n, f)


def test_a_failing_design_in_a_worker_is_one_line_and_the_running_one_finishes(tmp_path):
    # the synthesis of article-incomplete fails in every process (the worker
    # processes too: sitecustomize runs at each interpreter's start); the
    # other design, already running in the second worker, is finished
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(
        "from fourdof_edu.designs import Design\n"
        "from fourdof_edu.hinf import SynthesisError\n"
        "real = Design.synthesize\n"
        "def synthesize(self, *args, **kwargs):\n"
        f"    if self.name == {NAME!r}:\n"
        "        raise SynthesisError('No verified controller: planted')\n"
        "    return real(self, *args, **kwargs)\n"
        "Design.synthesize = synthesize\n")
    out = tmp_path / "out"
    res = run_module("reproduce", NAME, "pendulum-input", "--out", str(out), "--jobs", "2",
                     cwd=tmp_path, env={"PYTHONPATH": str(hook)})
    assert res.returncode == 1
    line = one_line_error(res.stderr)
    assert f"design {NAME}: SynthesisError: No verified controller: planted" in line
    assert not (out / NAME).exists()
    assert (out / "pendulum-input" / "summary.json").is_file()
    assert "done:" not in res.stdout


@pytest.mark.parametrize("after", [0.3, 3.0])
def test_ctrl_c_stops_the_workers(after, tmp_path):
    # Ctrl-C in a terminal interrupts the whole process group: the command
    # says so, exits 130, and no worker is left running; also while the
    # workers' server is still loading the library (no traceback from it)
    import signal
    import time
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", FOURDOF_EDU_CACHE="off")
    proc = subprocess.Popen(
        [sys.executable, "-m", "fourdof_edu", "reproduce", NAME, "pendulum-input",
         "--out", str(tmp_path / "out"), "--jobs", "2"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().startswith("reproducing 2 designs on 2 processes")
        time.sleep(after)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().endswith("interrupted") and "Traceback" not in err, err
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        ps = subprocess.run(["ps", "-o", "stat=", "--sid", str(proc.pid)],
                            capture_output=True, text=True).stdout.split()
        if all(s.startswith("Z") for s in ps):    # gone, or only waiting to be reaped
            break
        time.sleep(0.2)
    else:
        pytest.fail(f"worker processes still running after Ctrl-C: {ps}")
