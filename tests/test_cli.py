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
    # nothing is made for the design after it either (no folder up front),
    # and the --out folder this run made, left empty, is gone too (--jobs 1:
    # worker processes would not see the monkeypatch)
    assert main(["reproduce", NAME, "pendulum-input", "--out", str(out), "--jobs", "1"]) == 1
    capsys.readouterr()
    assert not out.exists()
    # with --force an old folder is replaced only by a complete new one
    (out / NAME).mkdir(parents=True)
    (out / NAME / "summary.json").write_text("{}")
    assert main(["reproduce", NAME, "pendulum-input", "--out", str(out), "--force",
                 "--jobs", "1"]) == 1
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == [NAME]
    assert [p.name for p in (out / NAME).iterdir()] == ["summary.json"]
    assert (out / NAME / "summary.json").read_text() == "{}"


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
    # one progress line above each design's block, counting the finished ones
    progress = [x for x in parallel.splitlines() if re.match(r"done \d of 2: ", x)]
    assert [x[:11] for x in progress] == ["done 1 of 2", "done 2 of 2"], parallel
    assert sorted(re.match(r"done \d of 2: (\S+) \(\d+\.\d s\)$", x).group(1)
                  for x in progress) == sorted(two)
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


@pytest.mark.parametrize("when", ["starting", "running"])
def test_ctrl_c_stops_the_workers(when, tmp_path):
    # Ctrl-C in a terminal interrupts the whole process group: the command
    # says so, exits 130, and no worker is left running; also while the
    # workers' server is still loading the library (no traceback from it).
    # Planted designs (below): nothing is computed, the workers only wait.
    import signal
    import time
    proc, marks = _planted(tmp_path, [NAME, "pendulum-input"], "--jobs", "2")
    try:
        assert proc.stdout.readline().startswith("reproducing 2 designs on 2 processes")
        if when == "starting":
            time.sleep(0.3)                 # the server is loading the library
        else:
            _until(lambda: all((marks / f"started-{n}").exists()
                               for n in (NAME, "pendulum-input")), "the two workers")
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    # which designs were written and which were stopped, in one line
    assert re.fullmatch(r"python -m fourdof_edu: interrupted: .*", last), err
    assert NAME in last and "pendulum-input" in last, last
    out_dir = tmp_path / "out"      # removed when it is left empty
    assert not out_dir.exists() or not any(".partial-" in p.name for p in out_dir.iterdir())
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        ps = subprocess.run(["ps", "-o", "stat=", "--sid", str(proc.pid)],
                            capture_output=True, text=True).stdout.split()
        if all(s.startswith("Z") for s in ps):    # gone, or only waiting to be reaped
            break
        time.sleep(0.2)
    else:
        pytest.fail(f"worker processes still running after Ctrl-C: {ps}")


# ------------------------------------------------------------- stopping, planted designs
# A design's synthesis replaced in every process of the run (sitecustomize
# runs at each interpreter's start, the fork server's too): it marks that it
# started, then fails at once (FAIL) or waits for a file RELEASE, then fails.
# Nothing is computed, so these runs take no CPU while they wait.
PLANT = """\
import os, sys, time
def _plant():
    from pathlib import Path
    from fourdof_edu.designs import Design
    from fourdof_edu.hinf import SynthesisError
    MARKS = Path(os.environ["FOURDOF_TEST_MARKS"])
    def synthesize(self, *args, **kwargs):
        (MARKS / ("started-" + self.name)).write_text(str(os.getpid()))
        if os.environ.get("FOURDOF_TEST_CACHE_PROBE"):
            from fourdof_edu import cache
            cache.cached("fourdof-test-probe", lambda: 1)
        if self.name == os.environ.get("FOURDOF_TEST_FAIL"):
            raise SynthesisError("No verified controller: planted")
        deadline = time.monotonic() + 120       # a bound, in case nothing stops us
        while not (MARKS / "release").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        raise SynthesisError("No verified controller: released")
    Design.synthesize = synthesize
# multiprocessing's resource tracker is a fresh interpreter too; it runs no
# design, so it is spared the library's import (two seconds of CPU a run)
if "resource_tracker" not in " ".join(getattr(sys, "orig_argv", [])):
    _plant()
"""
THREE = [NAME, "pendulum-input", "pendulum-nd"]


def _planted(tmp_path, names, *extra, env_extra=None):
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(PLANT)
    marks = tmp_path / "marks"
    marks.mkdir()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(hook),
               FOURDOF_TEST_MARKS=str(marks), FOURDOF_EDU_CACHE="off")
    env.update(env_extra or {})
    proc = subprocess.Popen(
        [sys.executable, "-m", "fourdof_edu", "reproduce", *names,
         "--out", str(tmp_path / "out"), *extra],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True)
    return proc, marks


def _until(condition, what, guard=120.0):
    """Poll ``condition`` until true; ``guard`` seconds only against a hang."""
    import time
    deadline = time.monotonic() + guard
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"still waiting for {what} after {guard:g} s")
        time.sleep(0.05)


def _session_processes(sid) -> list[str]:
    """The processes of session ``sid`` that still run (zombies only wait to be reaped)."""
    ps = subprocess.run(["ps", "-o", "pid=,stat=,args=", "--sid", str(sid)],
                        capture_output=True, text=True).stdout.splitlines()
    return [x for x in ps if x.split()[1:2] and not x.split()[1].startswith("Z")]


def _end_session(proc) -> None:
    import signal
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    if proc.poll() is None:
        proc.kill()
    proc.communicate()


def test_after_a_failure_no_queued_design_is_started(tmp_path):
    # three designs on two workers: the first fails while the second runs;
    # the third, which a ProcessPoolExecutor would already have handed to
    # a worker, is never started
    import select
    proc, marks = _planted(tmp_path, THREE, "--jobs", "2",
                           env_extra={"FOURDOF_TEST_FAIL": NAME})
    try:
        err = ""
        import time
        deadline = time.monotonic() + 120
        while f"design {NAME}:" not in err:
            assert time.monotonic() < deadline, f"no error line after 120 s: {err}"
            ready, _, _ = select.select([proc.stderr], [], [], 1.0)
            if ready:
                line = proc.stderr.readline()
                assert line, f"stderr closed before the error line: {err}"
                err += line
        # the second was handed out with the first: it runs (and waits)
        _until(lambda: (marks / "started-pendulum-input").exists(), "the second design")
        (marks / "release").write_text("")
        out, rest = proc.communicate(timeout=120)
        err += rest
    finally:
        _end_session(proc)
    assert proc.returncode == 1, err
    assert not (marks / "started-pendulum-nd").exists()
    assert "pendulum-nd" not in out and "pendulum-nd" not in err, (out, err)
    lines = err.splitlines()
    assert f"python -m fourdof_edu: error: design {NAME}: SynthesisError: " \
           "No verified controller: planted" in lines, err
    # the running one was finished (here: it failed too), and nothing is left
    assert "python -m fourdof_edu: error: design pendulum-input: SynthesisError: " \
           "No verified controller: released" in lines, err
    assert not (tmp_path / "out").exists()


def test_sighup_stops_a_run_as_sigterm_does():
    # SIGHUP (a terminal hang-up) has SIGTERM's handler (one _Run._handler for
    # both, exit status 128 + signal); the SIGTERM runs below cover it, so the
    # suite does not start a third run for it
    import signal
    from fourdof_edu.__main__ import _Run
    assert {signal.SIGINT, signal.SIGTERM, signal.SIGHUP} <= set(_Run.SIGNALS)


@pytest.mark.parametrize("signame", ["SIGKILL", "SIGTERM"])
def test_nothing_outlives_the_main_process(signame, tmp_path):
    # a grading script that captures the output and kills only the main
    # process: the fork server, the resource tracker and the workers end
    # too, the pipes close (communicate returns), no folder is left
    import signal
    sig = getattr(signal, signame)
    proc, marks = _planted(tmp_path, [NAME, "pendulum-input"], "--jobs", "2")
    try:
        _until(lambda: all((marks / f"started-{n}").exists()
                           for n in (NAME, "pendulum-input")), "the two workers")
        os.kill(proc.pid, sig)
        try:
            out, err = proc.communicate(timeout=60)     # a guard, not a speed claim
        except subprocess.TimeoutExpired:
            pytest.fail(f"the output pipes are still open after {signame} of the "
                        f"main process: {_session_processes(proc.pid)}")
        _until(lambda: not _session_processes(proc.pid),
               f"the processes of the run to end: {_session_processes(proc.pid)}",
               guard=30.0)
    finally:
        _end_session(proc)
    assert not (marks / "release").exists()
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 128 + sig, err
        assert "Traceback" not in err, err
        assert err.strip().splitlines()[-1] == (
            f"python -m fourdof_edu: stopped by {signame}: stopped {NAME}, "
            "pendulum-input"), err
    # the workers removed (SIGKILL) or the main process removed their
    # unfinished folders; the empty --out folder is gone or empty
    out_dir = tmp_path / "out"
    assert not out_dir.exists() or list(out_dir.iterdir()) == [], list(out_dir.iterdir())


def test_the_cache_warning_is_shown_once_not_once_per_worker(tmp_path):
    # a cache folder that cannot be made (a file is in the way; root too
    # cannot write there): one warning line from the main process, none
    # from the two workers that both use the cache
    (tmp_path / "afile").write_text("x")
    proc, marks = _planted(
        tmp_path, [NAME, "pendulum-input"], "--jobs", "2",
        env_extra={"FOURDOF_EDU_CACHE": str(tmp_path / "afile" / "cache"),
             "FOURDOF_TEST_CACHE_PROBE": "1", "FOURDOF_TEST_FAIL": NAME})
    try:
        _until(lambda: all((marks / f"started-{n}").exists()
                           for n in (NAME, "pendulum-input")), "the two workers")
        (marks / "release").write_text("")
        out, err = proc.communicate(timeout=120)
    finally:
        _end_session(proc)
    assert proc.returncode == 1, err
    warned = [x for x in err.splitlines() if "cannot be written" in x]
    assert len(warned) == 1, err
    assert warned[0].startswith("python -m fourdof_edu: warning: The design cache "
                                f"folder {str(tmp_path / 'afile' / 'cache')!r}"), err
    assert err.splitlines()[0] == warned[0]            # before any design's lines


def test_sigterm_stops_a_serial_run_too(tmp_path):
    # --jobs 1: the design is running in the command's own process; SIGTERM
    # stops it as Ctrl-C would, its unfinished folder removed, one line
    import signal
    proc, marks = _planted(tmp_path, [NAME, "pendulum-input"], "--jobs", "1")
    try:
        _until(lambda: (marks / f"started-{NAME}").exists(), "the first design")
        os.kill(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=60)         # a guard only
    finally:
        _end_session(proc)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == [
        f"python -m fourdof_edu: stopped by SIGTERM: stopped {NAME}; not started "
        "pendulum-input"], err
    assert not (marks / "started-pendulum-input").exists()
    assert not (tmp_path / "out").exists()


def test_a_complete_folder_replaces_the_old_one_only_in_place(tmp_path):
    from fourdof_edu.__main__ import _partial_folder, _put_in_place
    old = tmp_path / NAME
    old.mkdir()
    (old / "stale.png").write_text("old")
    work = _partial_folder(tmp_path, NAME)
    assert work.name == f".{NAME}.partial-{os.getpid()}"
    work.mkdir()
    (work / "summary.json").write_text("{}")
    _put_in_place(work, old)
    assert sorted(p.name for p in tmp_path.iterdir()) == [NAME]      # nothing aside
    assert [p.name for p in old.iterdir()] == ["summary.json"]


def test_the_watchdog_sees_a_main_process_that_is_not_yet_reaped():
    # a killed main process stays a zombie until its starter waits for it;
    # kill(pid, 0) still succeeds then, so the watchdog must not rely on it
    import signal
    import time
    from fourdof_edu.__main__ import _main_ended
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    fds = []
    try:
        pidfd = None
        if hasattr(os, "pidfd_open"):
            pidfd = os.pidfd_open(child.pid)
            fds.append(pidfd)
        for fd in {pidfd, None}:
            assert not _main_ended(child.pid, fd)
        os.kill(child.pid, signal.SIGKILL)
        deadline = time.monotonic() + 30            # a guard only
        while not all(_main_ended(child.pid, fd) for fd in {pidfd, None}):
            assert time.monotonic() < deadline, "a killed process still looks alive"
            time.sleep(0.05)
        os.kill(child.pid, 0)           # still there (a zombie): kill alone would not see it
    finally:
        for fd in fds:
            os.close(fd)
        child.kill()
        child.wait()
