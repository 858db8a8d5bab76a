"""Tests of fourdof_edu.hinf: hinfsyn and h2syn.

What each group proves:

* Random plants (seeded) against SLICOT sb10ad (``control.hinfsyn``):
  every controller we return is checked by an independent closed loop
  (``control.StateSpace.lft``), its poles and SLICOT's ab13dd norm
  (``control.linfnorm``): that proves our gamma is achieved. Optimality is
  checked three ways: (1) no stable SLICOT controller has a smaller norm
  than our gamma; (2) our gamma is at most 1e-3 above SLICOT's reported
  gamma, unless SLICOT's gamma is refuted, either Riccati-free (it is below
  the frequency-wise Parrott bound, which no controller can beat) or by an
  independent Riccati solver (scipy's QZ-based ``solve_continuous_are``
  with residual and stability checks added) that finds a gamma above
  SLICOT's infeasible; (3) on every plant, that independent solver finds
  gamma / (1 + 2e-3) infeasible. (3) relies on the Riccati theorem, solved by
  a different algorithm than ours; it is not a Riccati-free proof.
* SLICOT's reported gamma is NOT always right: on some plants (more often
  with D11 != 0) it is below the Parrott bound or its own controller exceeds
  it by far; the test counts these cases and prints them.
* Every SLICOT call runs in a child process with a CPU-time limit per plant;
  plants on which SLICOT fails or hangs are counted (and asserted to be a
  small minority) and still get all the checks that do not need SLICOT.
* h2syn against SLICOT sb10hd (``control.h2syn``): the H2-optimal
  controller is unique, so the norms and the controllers' frequency
  responses must agree.
* Riccati residuals, history consistency, each AssumptionError, and the
  thesis Appendix B interconnection (built with sysic), also badly scaled,
  and D-scaled as in DK-iteration (time constants over ten decades).
"""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
import scipy.linalg
import control

from fourdof_edu.hinf import (hinfsyn, h2syn, AssumptionError, HinfResult,
                              H2Result, GammaTrial)
from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug, nd2sys, zp2sys
from fourdof_edu.mutools import minv, mmult

from conftest import random_generalized_plant

N_RANDOM = 104          # random plants compared with sb10ad (26 of each kind)
N_H2 = 30               # random plants compared with sb10hd
# CPU seconds per SLICOT call before it counts as hung: the slowest answered
# calls here take 2.7 s (random plant 7) and 4.9 s (plant 49, gamma ~ 8e3);
# sb10ad does not return on plant 90 and the two stiff Appendix B variants.
SLICOT_CPU_LIMIT = 4.0
TOL = 1e-3


# ---------------------------------------------------------------------------
# Plants
# ---------------------------------------------------------------------------

def random_plant(seed, d11=None, d22=None):
    """A random generalized plant satisfying A1 to A4 (generically).

    n from 2 to 10, 1 or 2 controls and measurements, 1 to 3 extra w and z
    channels; A shifted so its rightmost eigenvalue has real part in
    [-1, 1] (mildly unstable or stable). seed % 4 selects D11 = D22 = 0,
    D11 != 0, D22 != 0, or both, unless d11/d22 say otherwise.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 11))
    m2, p2 = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    m1, p1 = p2 + int(rng.integers(1, 4)), m2 + int(rng.integers(1, 4))
    kind = seed % 4
    with_d11 = d11 if d11 is not None else kind in (1, 3)
    with_d22 = d22 if d22 is not None else kind in (2, 3)
    P = random_generalized_plant(rng, n, m1, m2, p1, p2, d11_scale=0.5 * with_d11,
                                 d22_scale=0.5 * with_d22)
    return P, p2, m2


def pendulum():
    """Linearized rotary pendulum of thesis 6.1 (states theta, theta', phi,
    phi'; input u = pivot acceleration; outputs theta, phi), with
    m g l_p / J_p = 40 1/s^2, m l_p / J_p = 30 1/m, l_a = 0.2 m."""
    a, b, la = 40.0, 30.0, 0.2
    return control.ss([[0, 1, 0, 0], [a, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
                      [[0], [b], [0], [1 / la]],
                      [[1, 0, 0, 0], [0, 0, 1, 0]], [[0], [0]])


def appendix_b(Wa=None, Wc=None, Wd=None, Wf=None, Wn=None, Wu=0.1, process=None):
    """The interconnection of thesis Appendix B, with its weights by default."""
    Wa = nd2sys([1000, 1], [1, 1000], 0.0005) if Wa is None else Wa
    Wc = daug(nd2sys([50], [100, 1]), nd2sys([1], [100, 1])) if Wc is None else Wc
    if Wd is None:
        Wd = zp2sys([-0.08 + .03j, -.08 - .03j, -.00001],
                    [-14, -15, -15, -1, -1, -1], 6000)
    Wf = nd2sys(10, [1, .01]) if Wf is None else Wf
    Wn = .01 * np.eye(2) if Wn is None else Wn
    process = pendulum() if process is None else process
    return sysic({'Process': process, 'Wa': Wa, 'Wc': Wc, 'Wd': Wd,
                  'Wu': Wu, 'Wf': Wf, 'Wn': Wn},
                 inputvar='[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}]',
                 outputvar='[Wu ; Wc ; Wd ; Wa ; r ;Process + Wn]',
                 input_to={'Process': '[u +Wf + pertin ]', 'Wf': '[ f ]',
                           'Wn': '[ n ]', 'Wu': '[ u ]',
                           'Wc': '[Process(1);Process(2)-r]',
                           'Wa': '[ a ]', 'Wd': '[ a-Wf ]'})


# The badly scaled variants of Appendix B: corners moved to 1e-4 rad/s and a
# zero/pole spread of 1e8 in W_a (the article design of chapter 5 has W_c
# at 1e-4 rad/s and W_a with a spread of 1e6).
SCALED_VARIANTS = {
    "thesis": {},
    "Wc_corner_1e-4": dict(Wc=daug(nd2sys([50e-2], [1, 1e-4]), nd2sys([1e-2], [1, 1e-4]))),
    "Wf_pole_1e-4": dict(Wf=nd2sys(10, [1, 1e-4])),
    "Wa_spread_1e8": dict(Wa=nd2sys([1e4, 1], [1, 1e4], 5e-5)),
}


# ---------------------------------------------------------------------------
# SLICOT in a child process, with a CPU-time limit per call
# ---------------------------------------------------------------------------

# The child imports numpy and python-control once, then forks one short-lived
# process per call with a CPU-time alarm (SIGPROF, whose default action ends
# the process): a call that hangs in SLICOT costs SLICOT_CPU_LIMIT CPU
# seconds and no new imports, and a loaded machine (which stretches the wall
# clock, not the CPU time) does not make an ordinary call look hung.
_WORKER = r"""
import json, os, signal, sys, time
import numpy as np, control, slycot
data = np.load(sys.argv[1])
start, limit = int(sys.argv[2]), float(sys.argv[3])
# one small call of each kind first, so that the forked processes below
# inherit every lazily imported module instead of importing it each time
_P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 1.0], [1.0, 0.0]])
control.hinfsyn(_P, 1, 1), control.h2syn(_P, 1, 1), control.linfnorm(_P)
print(json.dumps({"ready": True, "t": time.time()}), flush=True)


def solve(i):
    A, B, C, D = (data[f"{k}{i}"] for k in "ABCD")
    nmeas, ncon = int(data[f"nmeas{i}"]), int(data[f"ncon{i}"])
    mode, gamma = str(data[f"mode{i}"]), float(data[f"gamma{i}"])
    P = control.ss(A, B, C, D)
    if mode == "hinf":            # the optimum and its closed loop's norm
        K, CL, gam, rcond = control.hinfsyn(P, nmeas, ncon)
        stable = bool(np.max(np.linalg.eigvals(CL.A).real) < 0)
        norm = float(control.linfnorm(CL, tol=1e-10)[0]) if stable else None
        return {"gamma": float(gam), "stable": stable, "norm": norm}
    if mode == "h2":
        K = control.h2syn(P, nmeas, ncon)
        mats = [np.asarray(M, float) for M in (K.A, K.B, K.C, K.D)]
    elif gamma > 0:               # "sb10ad": a suboptimal controller at gamma (job 4)
        n, m, p = A.shape[0], B.shape[1], C.shape[0]
        out = slycot.sb10ad(n, m, p, ncon, nmeas, gamma, A, B, C, D, job=4)
        gamma, mats = float(out[0]), [np.asarray(M, float) for M in out[1:5]]
    else:                         # "sb10ad": the optimum, with the controller
        K, CL, gam, rcond = control.hinfsyn(P, nmeas, ncon)
        gamma, mats = float(gam), [np.asarray(M, float) for M in (K.A, K.B, K.C, K.D)]
    return {"gamma": gamma, "K": [M.tolist() for M in mats],
            "shapes": [M.shape for M in mats]}


for i in range(start, int(data["count"])):
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        signal.setitimer(signal.ITIMER_PROF, limit)
        t0 = time.process_time()
        try:
            out = {"ok": True, **solve(i)}
        except Exception as err:
            out = {"ok": False, "error": f"{type(err).__name__}: {err}"[:300]}
        out["cpu"] = time.process_time() - t0
        with os.fdopen(w, "w") as f:
            f.write(json.dumps(out))
        os._exit(0)
    os.close(w)
    with os.fdopen(r) as f:
        text = f.read()
    _, status = os.waitpid(pid, 0)
    if text:
        out = json.loads(text)
    elif os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGPROF:
        out = {"ok": False, "error": "timeout", "cpu": limit}
    else:
        out = {"ok": False, "error": "crashed"}
    out.update(i=i, t=time.time())
    print(json.dumps(out), flush=True)
"""


class SlicotRunner:
    """Runs SLICOT on a list of jobs in a child process, in the background.

    A job is ``(P, nmeas, ncon)`` or ``(P, nmeas, ncon, gamma)``; ``mode``
    is ``'hinf'`` (sb10ad's optimum, its closed loop's stability and ab13dd
    norm), ``'h2'`` (sb10hd's controller) or ``'sb10ad'`` (the controller
    at ``gamma`` by job 4, or the optimum's controller for ``gamma = 0``).
    The child handles the jobs one after another and prints one JSON line
    each, with the call's CPU time (``'cpu'``). A call that needs more than
    ``cpu_limit`` CPU seconds is recorded as ``'timeout'`` (hung). The wall
    clock only guards against a child that stops answering altogether
    (``backstop`` seconds without a line): it is then killed and a new one
    continues with the next job.
    """

    def __init__(self, plants, mode, cpu_limit=SLICOT_CPU_LIMIT, backstop=300.0):
        fd, self.path = tempfile.mkstemp(suffix=".npz")
        os.close(fd)
        arrays = {"count": len(plants)}
        for i, (P, nmeas, ncon, *gamma) in enumerate(plants):
            arrays.update({f"A{i}": np.asarray(P.A, float), f"B{i}": np.asarray(P.B, float),
                           f"C{i}": np.asarray(P.C, float), f"D{i}": np.asarray(P.D, float),
                           f"nmeas{i}": nmeas, f"ncon{i}": ncon, f"mode{i}": mode,
                           f"gamma{i}": gamma[0] if gamma else 0.0})
        np.savez(self.path, **arrays)
        self.count, self.cpu_limit, self.timeout = len(plants), cpu_limit, backstop
        self.results, self.proc = {}, None
        self._start(0)

    def _start(self, first):
        self.proc = None
        if first >= self.count:
            return
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _WORKER, self.path, str(first), str(self.cpu_limit)],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
        self.waiting_for, self.since = first, time.time()

    def get(self, i):
        while i not in self.results:
            proc = self.proc
            if proc is None:        # cannot happen: every index gets a result
                raise RuntimeError(f"SLICOT runner lost job {i}")
            left = self.since + self.timeout - time.time()
            ready = select.select([proc.stdout], [], [], max(left, 0.0))[0]
            line = proc.stdout.readline() if ready else ""
            if line:
                out = json.loads(line)
                if "ready" in out:  # imports done
                    self.since = out["t"]
                    continue
                self.results[out["i"]] = out
                self.waiting_for, self.since = out["i"] + 1, out["t"]
                continue
            if ready:               # end of file: the child died
                proc.wait()
                self.results[self.waiting_for] = {"ok": False, "error": "crashed"}
            else:                   # no answer at all for `backstop` seconds
                proc.kill()
                proc.wait()
                self.results[self.waiting_for] = {"ok": False, "error": "timeout"}
            self._start(self.waiting_for + 1)
        return self.results[i]

    def all(self):
        """Every job's result, in order (waits for the last), then close."""
        try:
            return [self.get(i) for i in range(self.count)]
        finally:
            self.close()

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if os.path.exists(self.path):
            os.unlink(self.path)


@pytest.fixture(scope="module")
def slicot_hinf():
    """One SLICOT child for the random plants and then the Appendix B
    variants. (Two children in parallel were slower on a loaded 2-core
    machine: SLICOT then ran into its time limit on ordinary plants.)"""
    plants = [random_plant(seed) for seed in range(N_RANDOM)]
    plants += [(appendix_b(**kw), 3, 2) for kw in SCALED_VARIANTS.values()]
    runner = SlicotRunner(plants, "hinf")
    yield runner
    runner.close()


@pytest.fixture(scope="module")
def slicot_h2():
    plants = [random_plant(1000 + seed, d11=False) for seed in range(N_H2)]
    runner = SlicotRunner(plants, "h2")
    yield runner
    runner.close()


# ---------------------------------------------------------------------------
# Independent checks (not using fourdof_edu.hinf)
# ---------------------------------------------------------------------------

def parts(P, nmeas, ncon):
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    p1, m1 = C.shape[0] - nmeas, B.shape[1] - ncon
    return dict(A=A, B1=B[:, :m1], B2=B[:, m1:], C1=C[:p1], C2=C[p1:],
                D11=D[:p1, :m1], D12=D[:p1, m1:], D21=D[p1:, :m1],
                D22=D[p1:, m1:], m1=m1, p1=p1)


def riccati_residual(A, B, C1, D1, gamma, m1, X):
    """Relative residual of the general H-infinity (or H2, m1 = 0) Riccati
    equation A'X + XA + C1'C1 - (XB + C1'D1) R^-1 (B'X + D1'C1) = 0 with
    R = D1'D1 - diag(gamma^2 I_m1, 0)."""
    R = D1.T @ D1
    R[:m1, :m1] -= gamma ** 2 * np.eye(m1)
    S = C1.T @ D1
    quad = (X @ B + S) @ np.linalg.solve(R, B.T @ X + S.T)
    res = A.T @ X + X @ A + C1.T @ C1 - quad
    scale = 2 * np.linalg.norm(A.T @ X, 1) + np.linalg.norm(C1.T @ C1, 1) + np.linalg.norm(quad, 1)
    closed = A - B @ np.linalg.solve(R, B.T @ X + S.T)
    return np.linalg.norm(res, 1) / scale, closed


def scipy_riccati(A, B, C1, D1, gamma, m1):
    """Stabilizing solution by scipy (QZ on the extended pencil), or None.

    scipy does not check its answer: near the imaginary axis it can return
    a matrix that does not solve the equation at all, so the residual and
    the stability of the closed-loop matrix are checked here.
    """
    R = D1.T @ D1
    R[:m1, :m1] -= gamma ** 2 * np.eye(m1)
    try:
        X = scipy.linalg.solve_continuous_are(A, B, C1.T @ C1, R, s=C1.T @ D1)
    except (np.linalg.LinAlgError, ValueError):
        return None
    rel, closed = riccati_residual(A, B, C1, D1, gamma, m1, X)
    ev = np.linalg.eigvals(closed)
    if rel > 1e-8 or np.max(ev.real) >= -1e-9 * max(1.0, np.linalg.norm(closed, 1)):
        return None
    return (X + X.T) / 2


def independent_feasible(P, nmeas, ncon, gamma):
    """Is gamma achievable (Riccati theorem, scipy's solver)?"""
    d = parts(P, nmeas, ncon)
    if gamma <= parrott(P, nmeas, ncon):
        return False
    X = scipy_riccati(d["A"], np.hstack([d["B1"], d["B2"]]), d["C1"],
                      np.hstack([d["D11"], d["D12"]]), gamma, d["m1"])
    Y = scipy_riccati(d["A"].T, np.vstack([d["C1"], d["C2"]]).T, d["B1"].T,
                      np.vstack([d["D11"], d["D21"]]).T, gamma, d["p1"])
    if X is None or Y is None:
        return False
    for M in (X, Y):
        if np.linalg.eigvalsh(M).min() < -1e-8 * np.linalg.norm(M, 1):
            return False
    return bool(np.max(np.abs(np.linalg.eigvals(X @ Y))) < gamma ** 2)


def _perp_norms(G11, G12, G21):
    U, s, _ = np.linalg.svd(G12)
    r = int(np.sum(s > 1e-12 * max(s[0], 1)))
    _, s2, Vh = np.linalg.svd(G21)
    r2 = int(np.sum(s2 > 1e-12 * max(s2[0], 1)))
    top, left = U[:, r:].conj().T @ G11, G11 @ Vh[r2:].conj().T
    return max(np.linalg.norm(top, 2) if top.size else 0.0,
               np.linalg.norm(left, 2) if left.size else 0.0)


def parrott(P, nmeas, ncon, omega=None):
    """Parrott lower bound on any achievable gamma (Riccati-free).

    At each frequency the closed loop is P11 + P12 Q P21 for some matrix Q,
    and no Q makes it smaller than the part of P11 outside the range of P12
    and the row space of P21. omega=None: only s = infinity (D11).
    """
    d = parts(P, nmeas, ncon)
    best = _perp_norms(d["D11"], d["D12"], d["D21"])
    for w in ([] if omega is None else omega):
        G = P(1j * w)
        G = np.asarray(G).reshape(P.noutputs, P.ninputs)
        m1, p1 = d["m1"], d["p1"]
        best = max(best, _perp_norms(G[:p1, :m1], G[:p1, m1:], G[p1:, :m1]))
    return best


def independent_closed_loop(P, K, nmeas, ncon):
    """Closed loop by python-control's own LFT (not ours)."""
    Kss = control.ss(K.A, K.B, K.C, K.D)
    return control.ss(P.A, P.B, P.C, P.D).lft(Kss, nu=ncon, ny=nmeas)


def check_verified(P, res, nmeas, ncon, tol=TOL):
    """The returned controller achieves res.gamma: independent closed loop,
    its poles and SLICOT's ab13dd norm."""
    CL = independent_closed_loop(P, res.K, nmeas, ncon)
    poles = CL.poles()
    assert np.max(poles.real) < 0, f"closed loop unstable: {poles[np.argmax(poles.real)]}"
    norm = control.linfnorm(CL, tol=1e-10)[0]
    assert norm <= res.gamma * (1 + tol), (norm, res.gamma)
    # our own CL is the same system
    ours = control.linfnorm(res.CL, tol=1e-10)[0]
    assert abs(ours - norm) <= 1e-6 * norm
    return norm


# ---------------------------------------------------------------------------
# Against SLICOT sb10ad on random plants
# ---------------------------------------------------------------------------

_SUMMARY = {}


@pytest.mark.parametrize("seed", range(N_RANDOM))
def test_random_plant_against_slicot(seed, slicot_hinf):
    P, nmeas, ncon = random_plant(seed)
    res = hinfsyn(P, nmeas, ncon)
    assert isinstance(res, HinfResult)
    check_verified(P, res, nmeas, ncon)
    # our gamma is above every lower bound
    lower = parrott(P, nmeas, ncon, np.logspace(-2, 2, 60))
    assert res.gamma > lower
    # near-optimality by an independent Riccati solver (same theorem)
    assert independent_feasible(P, nmeas, ncon, res.gamma)
    # (a controller near the optimum that is fragile, whose loop moves with
    # the last digits of K, is rejected: then the design backs off)
    fragile = any(t.test == "fragile" for t in res.history)
    assert not independent_feasible(
        P, nmeas, ncon, res.gamma / (1 + 2 * TOL) / (1 + (res.backoff if fragile else 0)))

    sl = slicot_hinf.get(seed)
    if not sl["ok"]:
        _SUMMARY[seed] = ("slicot hung" if sl["error"] == "timeout" else
                          "slicot failed", sl["error"])
        return
    # no stable SLICOT controller beats ours
    if sl["stable"]:
        assert sl["norm"] >= res.gamma / (1 + TOL), (sl["norm"], res.gamma)
    if res.gamma <= sl["gamma"] * (1 + TOL):
        _SUMMARY[seed] = ("agree", res.gamma / sl["gamma"] - 1)
        return
    # SLICOT reports a lower gamma: it must be refuted
    if sl["gamma"] <= lower:
        _SUMMARY[seed] = ("slicot below Parrott bound", sl["gamma"], res.gamma)
    else:
        # the independent solver finds a gamma above SLICOT's infeasible
        probe = res.gamma / (1 + 2 * TOL)
        assert probe > sl["gamma"] * (1 + TOL), (res.gamma, sl["gamma"])
        _SUMMARY[seed] = ("slicot refuted by scipy Riccati", sl["gamma"], res.gamma)


def test_random_plant_summary(slicot_hinf, capsys):
    """SLICOT failures are a small minority; print what happened."""
    for seed in range(N_RANDOM):
        if seed not in _SUMMARY:          # this test run on its own
            sl = slicot_hinf.get(seed)
            _SUMMARY[seed] = (("slicot hung" if sl["error"] == "timeout" else
                               "slicot failed", sl["error"]) if not sl["ok"]
                              else ("not compared",))
    kinds = {}
    for seed, entry in _SUMMARY.items():
        kinds.setdefault(entry[0], []).append(seed)
    with capsys.disabled():
        print(f"\nhinfsyn vs SLICOT sb10ad on {N_RANDOM} random plants:")
        for kind, seeds in sorted(kinds.items()):
            print(f"  {kind}: {len(seeds)} {seeds if len(seeds) < 40 else ''}")
        agree = [e[1] for e in _SUMMARY.values() if e[0] == "agree"]
        if agree:
            print(f"  agreeing: gamma_ours / gamma_slicot - 1 in "
                  f"[{min(agree):.2e}, {max(agree):.2e}]")
        cpu = [slicot_hinf.get(seed).get("cpu", 0.0) for seed in range(N_RANDOM)
               if slicot_hinf.get(seed)["ok"]]
        print(f"  SLICOT's CPU time per answered call: at most {max(cpu):.2f} s "
              f"(limit {SLICOT_CPU_LIMIT} s)")
    # A call that runs into the CPU-time limit is counted apart (the limit
    # is on CPU time, so a loaded machine does not cause it: these are
    # SLICOT's own hangs, rare). Of the plants SLICOT answered, few fail and
    # most agree.
    failed = len(kinds.get("slicot failed", []))
    answered = N_RANDOM - len(kinds.get("slicot hung", []))
    assert answered >= 0.9 * N_RANDOM
    assert failed <= 0.1 * answered
    assert len(kinds.get("agree", [])) >= 0.6 * (answered - failed)


# ---------------------------------------------------------------------------
# Riccati equations, history, gamma bounds
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2, 3, 9, 14])
def test_riccati_residuals_and_tests(seed):
    P, nmeas, ncon = random_plant(seed)
    res = hinfsyn(P, nmeas, ncon)
    d = parts(P, nmeas, ncon)
    n = d["A"].shape[0]
    g = res.gamma_design          # X, Y and the Hamiltonians are at this level
    rx, cx = riccati_residual(d["A"], np.hstack([d["B1"], d["B2"]]), d["C1"],
                              np.hstack([d["D11"], d["D12"]]), g, d["m1"], res.X)
    ry, cy = riccati_residual(d["A"].T, np.vstack([d["C1"], d["C2"]]).T, d["B1"].T,
                              np.vstack([d["D11"], d["D21"]]).T, g, d["p1"], res.Y)
    assert rx < 1e-8 and ry < 1e-8, (rx, ry)
    # stabilizing, symmetric, positive semidefinite, coupling
    assert np.max(np.linalg.eigvals(cx).real) < 0
    assert np.max(np.linalg.eigvals(cy).real) < 0
    for M in (res.X, res.Y):
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() >= -1e-8 * np.linalg.norm(M, 1)
    assert np.max(np.abs(np.linalg.eigvals(res.X @ res.Y))) < g ** 2
    # [I; X] spans an invariant subspace of hamx (that is the Riccati
    # equation again, through the returned Hamiltonian)
    for H, M in ((res.hamx, res.X), (res.hamy, res.Y)):
        assert H.shape == (2 * n, 2 * n)
        V = np.vstack([np.eye(n), M])
        HV = H @ V
        assert np.linalg.norm(HV - V @ HV[:n]) <= 1e-8 * np.linalg.norm(H, 1) * max(1, np.linalg.norm(V, 1)) ** 2


def test_history_is_consistent():
    """Feasibility is monotone in gamma: every gamma shown infeasible lies
    below every feasible one (a second opinion, phase 'confirm', overrides
    a first verdict); the last entry is the accepted design."""
    for seed in range(8):
        P, nmeas, ncon = random_plant(seed)
        res = hinfsyn(P, nmeas, ncon)
        assert all(isinstance(t, GammaTrial) for t in res.history)
        verdict = {}
        for t in res.history:
            if t.phase in ("bracket", "bisection"):
                verdict[t.gamma] = t.feasible
            elif t.phase == "confirm":
                assert t.gamma in verdict and not verdict[t.gamma]
                verdict[t.gamma] = t.feasible
        bad = [g for g, ok in verdict.items() if not ok]
        good = [g for g, ok in verdict.items() if ok]
        assert max(bad) < min(good)
        for t in res.history:
            assert (t.stage is None) == (t.test is None)
            if not t.feasible:
                assert t.stage in ("D11", "X", "Y", "coupling", "controller")
                assert t.test in ("parrott", "imaginary_axis", "complementarity",
                                  "symmetry", "positive_semidefinite",
                                  "spectral_radius", "ill_conditioned",
                                  "unstable", "norm_above_gamma", "norm_failed")
        last = res.history[-1]
        assert last.phase == "design" and last.feasible
        assert last.gamma == res.gamma_design
        # the final bracket: its lower end was confirmed, it is tol wide
        confirmed = [t.gamma for t in res.history
                     if t.phase == "confirm" and not t.feasible]
        assert res.gamma_lower in confirmed
        assert res.gamma_riccati == min(good)
        assert res.gamma_riccati <= res.gamma_lower * (1 + TOL)
        assert res.gamma_lower < res.gamma <= res.gamma_design * (1 + TOL)
        assert res.backoff == res.gamma_design / res.gamma_riccati - 1 >= 0


def test_static_plant_reaches_the_parrott_bound():
    """A plant without states: the optimum is exactly the Parrott bound of
    D11 (Parrott's theorem), a Riccati-free reference."""
    rng = np.random.default_rng(7)
    D = rng.standard_normal((4, 4))
    P = control.ss(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((4, 0)), D)
    res = hinfsyn(P, 1, 1)
    bound = parrott(P, 1, 1)
    assert bound < res.gamma <= bound * (1 + TOL)
    # the closed loop D11 + D12 Dk (I - D22 Dk)^-1 D21, by hand
    Dk = np.asarray(res.K.D)
    closed = D[:3, :3] + D[:3, 3:] @ Dk @ np.linalg.solve(np.eye(1) - D[3:, 3:] @ Dk, D[3:, :3])
    assert np.linalg.norm(closed, 2) <= res.gamma * (1 + 1e-12)
    assert np.linalg.norm(closed - np.asarray(res.CL.D)) <= 1e-12 * np.linalg.norm(closed)


def test_gmin_gmax():
    P, nmeas, ncon = random_plant(5)
    free = hinfsyn(P, nmeas, ncon)
    # gmax below the optimum: a clear error, not a controller
    with pytest.raises(ValueError, match="gmax"):
        hinfsyn(P, nmeas, ncon, gmax=free.gamma * 0.9)
    # gmin above the optimum is feasible: the design is made at gmin
    res = hinfsyn(P, nmeas, ncon, gmin=free.gamma * 1.5)
    assert res.gamma_design == free.gamma * 1.5 >= res.gamma
    check_verified(P, res, nmeas, ncon)
    # a bracket around the optimum
    res = hinfsyn(P, nmeas, ncon, gmin=free.gamma * 0.5, gmax=free.gamma * 2)
    assert abs(res.gamma / free.gamma - 1) <= 2 * TOL
    # a coarser tolerance gives a coarser, still verified gamma
    res = hinfsyn(P, nmeas, ncon, tol=0.1)
    assert free.gamma / (1 + TOL) <= res.gamma <= res.gamma_lower * 1.1 ** 2
    assert res.gamma_riccati <= res.gamma_lower * 1.1
    check_verified(P, res, nmeas, ncon, tol=0.1)
    with pytest.raises(ValueError, match="gmin"):
        hinfsyn(P, nmeas, ncon, gmin=2.0, gmax=1.0)
    with pytest.raises(ValueError, match="tol"):
        hinfsyn(P, nmeas, ncon, tol=-1)


# ---------------------------------------------------------------------------
# The thesis interconnection (Appendix B), also badly scaled
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("variant", list(SCALED_VARIANTS))
def test_appendix_b(variant, slicot_hinf, capsys):
    P = appendix_b(**SCALED_VARIANTS[variant])
    t0 = time.perf_counter()
    res = hinfsyn(P, 3, 2)
    elapsed = time.perf_counter() - t0
    norm = check_verified(P, res, 3, 2)
    assert res.K.ninputs == 3 and res.K.noutputs == 2
    assert list(res.K.output_labels) == ["a", "u"]
    sl = slicot_hinf.get(N_RANDOM + list(SCALED_VARIANTS).index(variant))
    with capsys.disabled():
        print(f"\nAppendix B [{variant}]: {P.nstates} states, gamma = "
              f"{res.gamma:.6g} (||CL|| = {norm:.6g}, {elapsed:.2f} s, "
              f"{len(res.history)} trials); SLICOT: "
              f"{sl['gamma'] if sl['ok'] else sl['error']}")
    if sl["ok"]:
        assert res.gamma <= sl["gamma"] * (1 + TOL)
        if sl["stable"]:
            assert sl["norm"] >= res.gamma / (1 + TOL)


def test_appendix_b_mutools_call():
    """The thesis call hinfsyn(System, Nmeas, Ncon, 90, 110, ...)."""
    P = appendix_b()
    res = hinfsyn(P, 3, 2, gmin=90, gmax=110)
    check_verified(P, res, 3, 2)
    assert 100.0 < res.gamma <= 100.0 * (1 + 2 * TOL)


def test_appendix_b_invariant_under_scaling():
    """Scaling u, y and the states does not change what a controller can
    achieve: gamma must not move (the normalization and balancing make the
    badly scaled versions as easy as the original)."""
    P = appendix_b()
    base = hinfsyn(P, 3, 2).gamma
    A, B, C, D = (np.asarray(M) for M in (P.A, P.B, P.C, P.D))
    n = A.shape[0]
    for cu, cy, spread in ((1e-4, 1e4, 0), (1e4, 1e-3, 0), (1, 1, 4), (1e-3, 1e3, 4)):
        su = np.r_[np.ones(5), cu * np.ones(2)]
        sy = np.r_[np.ones(5), cy * np.ones(3)]
        T = np.logspace(-spread, spread, n)
        Ps = control.ss(A * T[None, :] / T[:, None], B * su[None, :] / T[:, None],
                        sy[:, None] * C * T[None, :], sy[:, None] * D * su[None, :])
        res = hinfsyn(Ps, 3, 2)
        assert abs(res.gamma / base - 1) <= TOL, (cu, cy, spread, res.gamma, base)
        check_verified(Ps, res, 3, 2)


def dscaled_appendix_b(pole_split=0.0):
    """Appendix B times a D-scale from DK-iteration: D P D^-1.

    The plant is the Appendix B interconnection with the pendulum of the
    script that found the failure (a_g = 3 g / (2 L), b_u = 3 / (2 L),
    L = 0.129 m, l_a = 0.085 m). D(s) is the third-order fit of the first
    mu-scaling (rounded): zeros at 3.4e-3, 0.21 and 1e5 rad/s, poles at
    1.305 (double, split by pole_split) and 21.1 rad/s. D multiplies the
    first output, D^-1 the first input, so D^-1 brings a pole at -1e5 next
    to the weights' corners at 1e-5: time constants over ten decades.
    """
    g, L_rod, l_a = 9.81, 0.129, 0.085
    b_u = 3 / (2 * L_rod)
    process = control.ss([[0, 1, 0, 0], [g * b_u, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
                         [[0], [b_u], [0], [1 / l_a]],
                         [[1, 0, 0, 0], [0, 0, 1, 0]], [[0], [0]])
    P0 = appendix_b(process=process)
    D = zp2sys([-3.395e-3, -0.2083, -1e5],
               [-21.13, -1.305 * (1 + pole_split), -1.305 * (1 - pole_split)],
               4.465e-4)
    # built as DK-iteration builds it (mu-Tools mmult and minv)
    P = mmult(daug(D, np.eye(P0.noutputs - 1)), P0,
              minv(daug(D, np.eye(P0.ninputs - 1))))
    assert P.nstates == P0.nstates + 6
    return P


def test_dscaled_appendix_b():
    """Regression: on the D-scaled plant of DK-iteration every gamma failed
    (test 'symmetry': ||X - X'|| / ||X|| ~ 1e-4). X2 X1^-1 lost accuracy
    because the symplectic balancing of the Hamiltonian made X1 ill
    conditioned (cond ~ 1e10); it also misplaced near-axis eigenvalues, so
    that feasible gammas looked infeasible. Now X is refined by Newton's
    method and the Hamiltonian is not rebalanced on top of the state
    balancing."""
    P = dscaled_appendix_b()
    res = hinfsyn(P, 3, 2)
    norm = check_verified(P, res, 3, 2)
    # gamma is near the optimum: the central controller's norm comes close
    # to gamma only there, and it lies above the frequency-wise Parrott
    # bound (on the band where P is not so large that it cancels)
    assert norm >= res.gamma / (1 + 10 * TOL)
    assert res.gamma > parrott(P, 3, 2, np.logspace(-3, 3, 61))
    # a DK-iteration of this design reaches gamma ~ 0.87 with a nearby fit
    assert res.gamma < 1.0
    # gamma depends continuously on the data: splitting the double pole of
    # D by 1e-4 hardly moves it (the symplectic balancing moved it to 1.05)
    split = hinfsyn(dscaled_appendix_b(pole_split=1e-4), 3, 2)
    assert abs(split.gamma / res.gamma - 1) <= 1e-2, (split.gamma, res.gamma)
    # the Riccati solutions solve their equations in P's coordinates
    n = P.nstates
    for H, M in ((res.hamx, res.X), (res.hamy, res.Y)):
        A, G, Q = H[:n, :n], -H[:n, n:], -H[n:, :n]
        R = A.T @ M + M @ A - M @ G @ M + Q
        xn = np.linalg.norm(M)
        assert np.linalg.norm(R) <= 1e-9 * (np.linalg.norm(Q) + 2 * np.linalg.norm(A) * xn
                                            + np.linalg.norm(G) * xn ** 2)
        assert np.max(np.linalg.eigvals(A - G @ M).real) < 0


def test_newton_refinement_recovers_the_riccati_solution():
    """Newton's method on the Riccati equation, started from a perturbed
    solution, returns scipy's solution (another algorithm) to high
    accuracy; the perturbation is the size of the asymmetry seen on the
    D-scaled plant."""
    from fourdof_edu.hinf import _newton_refine, _riccati_residual
    rng = np.random.default_rng(3)
    n = 6
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, 2))
    C = rng.standard_normal((3, n))
    G, Q = B @ B.T, C.T @ C
    X = scipy.linalg.solve_continuous_are(A, B, Q, np.eye(2))
    E = rng.standard_normal((n, n))
    X0 = X + 1e-4 * np.linalg.norm(X) * (E + E.T) / np.linalg.norm(E + E.T)
    rel0 = _riccati_residual(A, G, Q, X0)[1]
    Xn, rel = _newton_refine(A, G, Q, X0, rel0)
    assert rel < 1e-14 < rel0
    assert np.linalg.norm(Xn - X) <= 1e-10 * np.linalg.norm(X)


def test_unpaired_eigenvalue_counts_as_on_the_axis():
    """The eigenvalues of a Hamiltonian come in pairs s, -conj(s). Rounding
    can push two simple axis eigenvalues (here j and 3j) off the axis by far
    more than eps * ||H||, one to each side, so that exactly n look stable;
    they have no partner, and the 'imaginary_axis' test must still fire.
    With genuine partners (-d +- j and d +- j) it must not."""
    from fourdof_edu.hinf import _riccati
    d = 1e-6

    def rot(re, im):
        return np.array([[re, im], [-im, re]])

    lonely = scipy.linalg.block_diag(rot(-d, 1.0), rot(d, 3.0))
    r = _riccati(lonely)
    assert r.X is None and r.test == "imaginary_axis" and "no partner" in r.detail
    paired = scipy.linalg.block_diag(rot(-d, 1.0), rot(d, 1.0))
    assert _riccati(paired).test != "imaginary_axis"


# ---------------------------------------------------------------------------
# Assumption errors
# ---------------------------------------------------------------------------

def _small(Wc=1.0, Wn=0.01, Wu=0.1, G=None):
    """SISO loop: z = [Wc G u; Wu u], y = G u + Wn n, w = n."""
    G = control.tf([1], [1, 1]) if G is None else G
    return sysic({'G': G, 'Wc': Wc, 'Wn': Wn, 'Wu': Wu},
                 inputvar='[d{1}; n{1}; u{1}]', outputvar='[Wc; Wu; G + Wn]',
                 input_to={'G': '[u + d]', 'Wc': '[G]', 'Wn': '[n]', 'Wu': '[u]'})


ASSUMPTION_CASES = {
    # an integrator on the fault weight: the controls cannot move its state
    "A1_stabilizable_Wf_integrator": (
        lambda: appendix_b(Wf=nd2sys(10, [1, 0])), "A1",
        ["not stabilizable", "s = 0", "Wf_x", "integrator", "left half plane"]),
    # an unstable mode the control does not reach
    "A1_stabilizable_unstable": (
        lambda: control.ss([[1.0, 0], [0, -1]], [[1, 0], [0, 1]], [[1, 0], [0, 0], [1, 1]],
                           [[0, 0], [0, 1], [1, 0]]), "A1",
        ["not stabilizable", "s = 1", "B2"]),
    # an integrator on the penalised output, invisible to the controller
    "A1_detectable_Wc_integrator": (
        lambda: _small(Wc=control.tf([1], [1, 0])), "A1",
        ["not detectable", "s = 0", "Wc_x", "integrator"]),
    # the alarm a is a control signal but has no penalty (W_a = 0)
    "A2_D12_alarm_unpenalised": (
        lambda: appendix_b(Wa=0.0), "A2",
        ["D12", "'a'", "alarm", "W_a"]),
    # W_a rolls off: no penalty at high frequency
    "A2_D12_alarm_rolls_off": (
        lambda: appendix_b(Wa=nd2sys([1], [1, 1000])), "A2",
        ["D12", "'a'", "high frequency"]),
    # no measurement noise
    "A2_D21_no_noise": (
        lambda: appendix_b(Wn=np.zeros((2, 2))), "A2",
        ["D21", "Process + Wn[0]", "W_n"]),
    # the alarm's penalties W_a and W_d both vanish at s = 0
    "A3_zero_at_dc": (
        lambda: appendix_b(Wa=nd2sys([0.5, 0], [1, 1000]),
                           Wd=zp2sys([-0.08 + .03j, -.08 - .03j, 0],
                                     [-14, -15, -15, -1, -1, -1], 6000)), "A3",
        ["A - jwI, B2; C1, D12", "s = 0", "left half plane"]),
    # a disturbance-free loop whose noise weight vanishes at s = 0
    "A4_noise_zero_at_dc": (
        lambda: sysic({'G': control.tf([1], [1, 1]), 'Wn': control.tf([0.01, 0], [1, 1]),
                       'Wu': 0.1}, inputvar='[n{1}; u{1}]', outputvar='[G; Wu; G + Wn]',
                      input_to={'G': '[u]', 'Wn': '[n]', 'Wu': '[u]'}), "A4",
        ["A - jwI, B1; C2, D21", "s = 0", "noise"]),
}


@pytest.mark.parametrize("case", list(ASSUMPTION_CASES))
def test_assumption_errors(case):
    build, name, words = ASSUMPTION_CASES[case]
    P = build()
    nmeas, ncon = (3, 2) if P.ninputs == 7 else (1, 1)
    for synth in (hinfsyn, h2syn):
        with pytest.raises(AssumptionError) as info:
            synth(P, nmeas, ncon)
        assert isinstance(info.value, ValueError)
        assert info.value.assumption == name
        message = str(info.value)
        assert message.startswith(f"Assumption {name} fails")
        for word in words:
            assert word in message, (word, message)


def test_d12_zero_is_rejected_at_once(capsys):
    """The plant SLICOT spins on: D12 = 0 (no control is penalised)."""
    P, nmeas, ncon = random_plant(3)
    D = np.asarray(P.D).copy()
    D[:P.noutputs - nmeas, P.ninputs - ncon:] = 0
    P0 = control.ss(P.A, P.B, P.C, D)
    t0 = time.perf_counter()
    with pytest.raises(AssumptionError, match="A2.*D12 does not have full column rank"):
        hinfsyn(P0, nmeas, ncon)
    elapsed = time.perf_counter() - t0
    with capsys.disabled():
        print(f"\nD12 = 0 rejected in {elapsed * 1e3:.2f} ms")


def test_sizes_that_cannot_satisfy_a2():
    # two controls but a single penalised output
    P = control.ss([[-1.0]], [[1, 1, 1]], [[1], [1]], [[0, 1, 1], [1, 0, 0]])
    with pytest.raises(AssumptionError, match="A2.*penalised outputs"):
        hinfsyn(P, 1, 2)
    # two measurements, one exogenous input
    P = control.ss([[-1.0]], [[1, 1]], [[1], [1], [1]], [[0, 1], [1, 0], [1, 0]])
    with pytest.raises(AssumptionError, match="A2.*measurements"):
        hinfsyn(P, 2, 1)


@pytest.mark.parametrize("nmeas, ncon, error, text", [
    (0, 1, ValueError, "nmeas is 0"),
    (3, 1, ValueError, r"nmeas is 3 but should be between 1 and 2 \(the measurements"
                       r" y, the last nmeas outputs of P\)\. P has 3 outputs and 2 "
                       r"inputs, and at least one output z must remain"),
    (1, 2, ValueError, r"ncon is 2 but should be exactly 1 \(the controls u, the last"
                       r" ncon inputs of P\)\. P has 3 outputs and 2 inputs, and at "
                       r"least one input w must remain"),
    (1.0, 1, TypeError, "nmeas should be an integer"),
    (1, True, TypeError, "ncon should be an integer"),
])
def test_bad_nmeas_ncon(nmeas, ncon, error, text):
    P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    for synth in (hinfsyn, h2syn):
        with pytest.raises(error, match=text):
            synth(P, nmeas, ncon)


def test_bad_plant_argument():
    with pytest.raises(TypeError, match="Parameter P"):
        hinfsyn("plant", 1, 1)


# ---------------------------------------------------------------------------
# h2syn against SLICOT sb10hd
# ---------------------------------------------------------------------------

def _h2_from_gramian(sys):
    A, B, C = (np.asarray(M) for M in (sys.A, sys.B, sys.C))
    W = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.sqrt(np.trace(C @ W @ C.T)))


@pytest.mark.parametrize("seed", range(N_H2))
def test_h2syn_against_slicot(seed, slicot_h2):
    P, nmeas, ncon = random_plant(1000 + seed, d11=False)
    res = h2syn(P, nmeas, ncon)
    assert isinstance(res, H2Result)
    CL = independent_closed_loop(P, res.K, nmeas, ncon)
    assert np.max(CL.poles().real) < 0
    norm = _h2_from_gramian(CL)
    assert abs(res.norm / norm - 1) <= 1e-9
    # the optimal cost from the two Riccati solutions (normalized case
    # formula, valid for any D12, D21 through R1 = D12'D12):
    d = parts(P, nmeas, ncon)
    rx, _ = riccati_residual(d["A"], d["B2"], d["C1"], d["D12"], 0.0, 0, res.X)
    ry, _ = riccati_residual(d["A"].T, d["C2"].T, d["B1"].T, d["D21"].T, 0.0, 0, res.Y)
    assert rx < 1e-8 and ry < 1e-8
    sl = slicot_h2.get(seed)
    assert sl["ok"], sl["error"]
    Ksl = control.ss(*[np.array(M, float).reshape(shape)
                       for M, shape in zip(sl["K"], sl["shapes"])])
    CLsl = independent_closed_loop(P, Ksl, nmeas, ncon)
    assert np.max(CLsl.poles().real) < 0
    norm_sl = _h2_from_gramian(CLsl)
    assert abs(norm / norm_sl - 1) <= 1e-6, (norm, norm_sl)
    # the H2-optimal controller is unique: same frequency response
    omega = np.logspace(-2, 2, 25)
    for w in omega:
        k1, k2 = np.asarray(res.K(1j * w)), np.asarray(Ksl(1j * w))
        assert np.linalg.norm(k1 - k2) <= 1e-5 * max(1.0, np.linalg.norm(k2))


def test_h2syn_rejects_d11():
    P, nmeas, ncon = random_plant(1, d11=True)
    with pytest.raises(AssumptionError, match="D11") as info:
        h2syn(P, nmeas, ncon)
    assert info.value.assumption == "D11"


def test_h2syn_textbook_value():
    """x' = x + w1 + u, z = [x; u], y = x + w2: both Riccati equations are
    2 X - X^2 + 1 = 0, X = Y = 1 + sqrt(2), and the optimal cost is
    trace(B1' X B1) + trace(F Y F') = X + X^3 with F = -X."""
    P = control.ss([[1.0]], [[1.0, 0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    res = h2syn(P, 1, 1)
    x = 1 + np.sqrt(2)
    assert np.allclose(res.X, x) and np.allclose(res.Y, x)
    assert abs(res.norm - np.sqrt(x + x ** 3)) <= 1e-12 * res.norm


def test_hinf_textbook_value():
    """Mixed sensitivity of an unstable first-order plant, whose optimal
    gamma is sqrt(5) (SLICOT: 2.2360679847)."""
    P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    res = hinfsyn(P, 1, 1)
    assert np.sqrt(5) < res.gamma <= np.sqrt(5) * (1 + TOL)
    assert res.gamma_lower < np.sqrt(5)
    check_verified(P, res, 1, 1)


def test_general_hamiltonian_is_the_thesis_one_under_its_assumptions():
    """Thesis 4.3.2's Riccati equations are the general (ZDG 17.1) ones when
    D11 = 0, D12 = [0; I], D21 = [0, I], D12' C1 = 0 and B1 D21' = 0: the
    Hamiltonians agree term by term, and the stabilising X solves the
    thesis' equation (checked by its residual)."""
    from fourdof_edu import hinf
    rng = np.random.default_rng(3)
    n, m1, m2, p1, p2 = 4, 3, 1, 3, 1
    A = rng.standard_normal((n, n))
    B1 = np.hstack([rng.standard_normal((n, m1 - p2)), np.zeros((n, p2))])
    B2 = rng.standard_normal((n, m2))
    C1 = np.vstack([rng.standard_normal((p1 - m2, n)), np.zeros((m2, n))])
    C2 = rng.standard_normal((p2, n))
    D12 = np.vstack([np.zeros((p1 - m2, m2)), np.eye(m2)])
    D21 = np.hstack([np.zeros((p2, m1 - p2)), np.eye(p2)])
    P = control.ss(A, np.hstack([B1, B2]), np.vstack([C1, C2]),
                   np.block([[np.zeros((p1, m1)), D12], [D21, np.zeros((p2, m2))]]))
    assert np.all(D12.T @ C1 == 0) and np.all(B1 @ D21.T == 0)
    gamma = 7.0
    Hx, Hy = hinf._hamiltonians(hinf._partition(P, p2, m2), gamma)
    thesis_x = np.block([[A, B1 @ B1.T / gamma ** 2 - B2 @ B2.T], [-C1.T @ C1, -A.T]])
    thesis_y = np.block([[A.T, C1.T @ C1 / gamma ** 2 - C2.T @ C2], [-B1 @ B1.T, -A]])
    np.testing.assert_allclose(Hx, thesis_x, atol=1e-12)
    np.testing.assert_allclose(Hy, thesis_y, atol=1e-12)
    # the stable invariant subspace of H_X gives X of the thesis' equation
    T, Z, sdim = scipy.linalg.schur(thesis_x, sort="lhp")
    assert sdim == n
    X = Z[n:, :n] @ np.linalg.inv(Z[:n, :n])
    residual = (X @ A + A.T @ X + C1.T @ C1
                - X @ (B2 @ B2.T - B1 @ B1.T / gamma ** 2) @ X)
    assert np.linalg.norm(residual) < 1e-9 * (1 + np.linalg.norm(X) ** 2)
