"""fourdof_edu side by side with dkpy on ALL of dkpy's DK-iteration examples.

dkpy (decargroup/dkpy on PyPI) computes the mu upper bound with an LMI per
frequency, solved by bisection with cvxpy, and runs DK-iteration with
SLICOT's sb10ad (``HinfSynSlicot``) or an LMI synthesis (``HinfSynLmi``)
and sb10yd D-scale fits. It is NOT a dependency of this project, not even
for tests: run this script in a scratch virtual environment that has dkpy
and sees this repository, for example

    python3 -m venv /tmp/dkpyvenv
    /tmp/dkpyvenv/bin/pip install dkpy==0.1.9   # brings cvxpy, clarabel, slycot
    OPENBLAS_NUM_THREADS=1 /tmp/dkpyvenv/bin/python benchmarks/dkpy_side_by_side.py

(the script puts the repository root on ``sys.path``). Options:
``--repeats R`` (default 3), ``--only 1,6`` (a subset of the examples),
``--no-clarabel`` (skip the one run of each LMI example with Clarabel in
place of MOSEK, which takes minutes before it fails) or ``--clarabel 3``
(only for these examples), ``--results FILE``
(write the Markdown table there).

dkpy 0.1.9's examples (``examples/`` of its source distribution) with a DK
iteration: 1-5 on Skogestad and Postlethwaite's distillation column
(section 8.12.4: ``example_skogestad2006_p325``, 61 frequencies in
[1e-3, 1e3] rad/s, blocks 1x1, 1x1 and the 2x2 performance block), 6 on
Mackenroth's aircraft (``example_mackenroth2004_p430``: 100 frequencies
2 pi [1e-2, 1e2] rad/s, a 2x2 uncertainty block and a non-square
performance block, 7 inputs by 8 outputs):

1. ``DkIterFixedOrder``, SLICOT synthesis, ``SsvLmiBisection(n_jobs=1)``,
   three iterations of fit order 4;
2. ``DkIterListOrder``, SLICOT synthesis, ``SsvLmiBisection()`` (its
   default ``n_jobs=-1``: one process per core), orders [4, 4, 0] three
   times;
3. ``DkIterAutoOrder`` (orders chosen up to 4, at most 3 iterations),
   ``HinfSynLmi`` and the SSV LMI with MOSEK, ``n_jobs=1``;
4. ``DkIterInteractiveOrder`` (asks for each order at a prompt, showing a
   plot), LMI synthesis and SSV with MOSEK, default ``n_jobs``; here the
   prompt is answered 4, 4, 4 and then Enter (end), the plots are not shown;
5. a custom ``DkIteration`` (order 4 three times), LMI synthesis and SSV
   with MOSEK, ``n_jobs=1``;
6. ``DkIterListOrder`` on the aircraft, LMI synthesis and SSV with MOSEK,
   default ``n_jobs``, orders [4, 4, 4].

MOSEK is not available here (a commercial solver). For 3-6 the script
records, one run each, what happens as written (cvxpy refuses the missing
solver), with Clarabel (cvxpy's default open solver) in place of MOSEK for
the LMI synthesis (unless ``--no-clarabel``), and with dkpy's SLICOT
synthesis ``HinfSynSlicot()`` and the SSV LMI keeping the example's
tolerances on Clarabel. It times them as the example files advise
without MOSEK ("see the DkIteration object settings from the first two
examples"): ``HinfSynSlicot()`` and ``SsvLmiBisection`` with its defaults,
keeping the example's iteration class, orders and ``n_jobs``. Ours is
``dkiter(P, n_y, n_u, blk, omega, order=4, target=None,
iterations=ITERATIONS)``: it goes on while the refined mu peak improves
(by ``DK_RTOL``), at most ITERATIONS designs, and returns the best; and,
once, with as many syntheses as dkpy ran (the same budget).

Measured for both final closed loops (``N`` of dkpy, ``res.CL`` of ours),
evaluated alike by python-control's dense evaluation ``N(1j * omega)``:
the largest real part of their poles (mu measures robustness only for a
stable loop), dkpy's own reported mu (its LMI bound on the design grid, for dkpy), the
peak of ``mussv`` on the design grid and on a grid 20x finer over the same
range, and SLICOT ``ab13md`` on the fine grid (padded to square blocks,
which changes nothing) as an independent check. Times: median of
``--repeats`` interleaved runs (dkpy, ours, dkpy, ...) in this one process.
"""

from __future__ import annotations

import builtins
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")      # example 4 draws plots

import time  # noqa: E402
import traceback  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), os.pardir))
sys.path.insert(0, ROOT)

INSTALL = (
    "dkpy is not installed in this Python ({exe}). It must never be a "
    "dependency of this project: install it in a scratch virtual environment "
    "with\n\n    python3 -m venv /tmp/dkpyvenv\n"
    "    /tmp/dkpyvenv/bin/pip install dkpy==0.1.9\n"
    "    OPENBLAS_NUM_THREADS=1 /tmp/dkpyvenv/bin/python "
    "benchmarks/dkpy_side_by_side.py\n")

ITERATIONS = 10      # our cap on designs; target=None stops when mu stalls
FINE = 20            # the check grid is this many times finer


def _mosek(dkpy, eps):
    return dict(solver="MOSEK", eps=eps)


def _examples(dkpy):
    """(number, title, problem, builder(variant)) for dkpy's six DK examples.
    ``variant`` is 'as written', 'clarabel' (MOSEK replaced by Clarabel),
    'slicot' (LMI synthesis replaced by HinfSynSlicot, the SSV LMI with the
    example's tolerances on its default solver) or 'advice' (what the
    example files advise without MOSEK: the settings of examples 1 and 2,
    HinfSynSlicot and SsvLmiBisection's defaults, keeping the example's
    iteration class, orders and n_jobs); examples 1 and 2 use SLICOT as
    written."""
    D = dkpy

    def synth(variant, strictness, eps):
        if variant in ("slicot", "advice"):
            return D.HinfSynSlicot()
        solver = (dict(solver="CLARABEL") if variant == "clarabel"
                  else _mosek(D, eps))
        return D.HinfSynLmi(lmi_strictness=strictness, solver_params=solver)

    def ssv(variant, n_jobs, eps, strictness=1e-7):
        kw = dict(bisection_atol=1e-5, bisection_rtol=1e-5, max_iterations=1000,
                  lmi_strictness=strictness)
        if variant == "advice":
            # the example files' own advice without MOSEK: "see the
            # DkIteration object settings from the first two examples",
            # i.e. SsvLmiBisection with its defaults (n_jobs as the example)
            kw = {}
        if variant == "clarabel":
            kw["solver_params"] = dict(solver="CLARABEL")
        elif variant not in ("slicot", "advice"):
            kw["solver_params"] = _mosek(D, eps)
        if n_jobs != "default":
            kw["n_jobs"] = n_jobs
        return D.SsvLmiBisection(**kw)

    def ex1(variant):
        return D.DkIterFixedOrder(
            controller_synthesis=D.HinfSynSlicot(),
            structured_singular_value=D.SsvLmiBisection(n_jobs=1),
            d_scale_fit=D.DScaleFitSlicot(), n_iterations=3, fit_order=4)

    def ex2(variant):
        return D.DkIterListOrder(
            controller_synthesis=D.HinfSynSlicot(),
            structured_singular_value=D.SsvLmiBisection(),
            d_scale_fit=D.DScaleFitSlicot(),
            fit_orders=[[4, 4, 0], [4, 4, 0], [4, 4, 0]])

    def ex3(variant):
        return D.DkIterAutoOrder(
            controller_synthesis=synth(variant, 1e-7, 1e-8),
            structured_singular_value=ssv(variant, 1, 1e-9),
            d_scale_fit=D.DScaleFitSlicot(), max_mu=1, max_mu_fit_error=1e-2,
            max_iterations=3, max_fit_order=4)

    def ex4(variant):
        return D.DkIterInteractiveOrder(
            controller_synthesis=synth(variant, 1e-7, 1e-8),
            structured_singular_value=ssv(variant, "default", 1e-9),
            d_scale_fit=D.DScaleFitSlicot(), max_fit_order=4)

    class MyDkIter(D.DkIteration):
        """examples/5_example_dk_iteration_custom.py: order 4, three times."""

        def __init__(self, *args):
            super().__init__(*args)
            self.my_iter_count = 0

        def _get_fit_order(self, iteration, omega, mu_omega, D_l_omega, D_r_omega,
                           P, K, block_structure):
            if self.my_iter_count < 3:
                self.my_iter_count += 1
                return 4
            return None

    def ex5(variant):
        return MyDkIter(synth(variant, 1e-7, 1e-8), ssv(variant, 1, 1e-9),
                        D.DScaleFitSlicot())

    def ex6(variant):
        return D.DkIterListOrder(
            controller_synthesis=synth(variant, 5e-7, 5e-8),
            structured_singular_value=ssv(variant, "default", 1e-9),
            d_scale_fit=D.DScaleFitSlicot(), fit_orders=[4, 4, 4])

    return [(1, "fixed order", "distillation", ex1, False),
            (2, "list of orders", "distillation", ex2, False),
            (3, "automatic order", "distillation", ex3, True),
            (4, "interactive order (answers 4, 4, 4, end)", "distillation", ex4, True),
            (5, "custom iteration", "distillation", ex5, True),
            (6, "non-square block (aircraft)", "aircraft", ex6, True)]


def _problem(dkpy, name):
    """(P, n_y, n_u, omega, dkpy structure, our blk)."""
    if name == "distillation":
        eg = dkpy.example_skogestad2006_p325()
        structure = [dkpy.ComplexFullBlock(1, 1), dkpy.ComplexFullBlock(1, 1),
                     dkpy.ComplexFullBlock(2, 2)]
        return (eg["P"], eg["n_y"], eg["n_u"], np.logspace(-3, 3, 61), structure,
                [[1, 1], [1, 1], [2, 2]])
    eg = dkpy.utilities.example_mackenroth2004_p430()
    omega = 2 * np.pi * np.logspace(np.log10(0.01), np.log10(100), 100)
    structure = [dkpy.ComplexFullBlock(eg["n_y_delta"], eg["n_u_delta"]),
                 dkpy.ComplexFullBlock(eg["n_w"], eg["n_z"])]
    # dkpy's ComplexFullBlock(n_exogenous_inputs, n_exogenous_outputs) is
    # our [r, c]: Delta_i maps c outputs z of P to r inputs w
    blk = [[eg["n_y_delta"], eg["n_u_delta"]], [eg["n_w"], eg["n_z"]]]
    return eg["P"], eg["n_y"], eg["n_u"], omega, structure, blk


class _Answers:
    """Stands in for ``input`` in example 4: the orders 4, 4, 4, then Enter."""

    def __init__(self):
        self.answers = ["4", "4", "4"]

    def __call__(self, prompt=""):
        return self.answers.pop(0) if self.answers else ""


def run_dkpy(dkpy, builder, variant, problem, interactive):
    P, n_y, n_u, omega, structure, _ = problem
    dk = builder(variant)
    saved_input = builtins.input
    if interactive:
        import matplotlib.pyplot as plt
        builtins.input = _Answers()
        plt.show = lambda *a, **k: None          # the prompt's plot
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            K, N, mu, iters, info = dk.synthesize(P, n_y, n_u, omega, structure)
    finally:
        builtins.input = saved_input
        if interactive:
            import matplotlib.pyplot as plt
            plt.close("all")
    return dict(K=K, N=N, mu=float(mu), syntheses=len(iters) + 1,
                order=K.nstates)


def run_ours(problem, iterations=ITERATIONS):
    from fourdof_edu.dk import dkiter
    P, n_y, n_u, omega, _, blk = problem
    res = dkiter(P, n_y, n_u, blk, omega, iterations=iterations, order=4,
                 target=None)
    return dict(K=res.K, N=res.CL, mu=float(res.mu_peak), syntheses=len(res.history),
                order=res.K.nstates, res=res)


def fine_grid(omega):
    return np.logspace(np.log10(omega[0]), np.log10(omega[-1]),
                       (omega.size - 1) * FINE + 1)


def response(N, omega):
    """(N, p, m) frequency response by python-control's dense evaluation,
    the one dkpy uses, for both closed loops alike."""
    return np.moveaxis(np.asarray(N(1j * omega)), -1, 0)


def check_mu(N, blk, omega, fine):
    """Largest real part of the closed loop's poles (mu is a robustness
    measure only for a stable loop); peaks of mussv on the design grid and
    on the fine grid; ab13md (padded square blocks, cold start) on the fine
    grid."""
    import slycot
    from fourdof_edu import mu as ours
    st = ours._Structure(blk)
    pole = float(np.max(np.linalg.eigvals(N.A).real)) if N.nstates else -np.inf
    grid = float(np.max(ours.mussv(response(N, omega), blk).upper))
    G = response(N, fine)
    res = ours.mussv(G, blk)
    nblock = np.array([b.size for b in st.blocks])
    itype = np.full(nblock.size, 2)
    ab = max(slycot.ab13md(M, nblock, itype)[0] for M in st.pad(G))
    return grid, float(np.max(res.upper)), pole, float(ab)


def _reraise_interrupts(exc):
    """Clarabel's Rust panics reach Python as pyo3's PanicException, a
    BaseException: dkpy's runs catch BaseException so that one crash does
    not end the run, but let an interrupt through."""
    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
        raise exc


def _first_line(exc):
    text = f"{type(exc).__name__}: {exc}".strip().splitlines()[0]
    return text[:110]


def side_by_side(dkpy, number, title, pname, builder, lmi, repeats, clarabel):
    problem = _problem(dkpy, pname)
    _, _, _, omega, _, blk = problem
    row = dict(number=number, title=title, problem=pname, lmi=lmi)

    def attempt(key, variant):
        """One run of a variant that is recorded, not timed."""
        t0 = time.perf_counter()
        try:
            out = run_dkpy(dkpy, builder, variant, problem, number == 4)
            row[key] = (f"ran: mu {out['mu']:.4f} in {time.perf_counter() - t0:.0f} s")
        except BaseException as exc:           # noqa: BLE001 (reported)
            _reraise_interrupts(exc)
            row[key] = f"{_first_line(exc)} after {time.perf_counter() - t0:.0f} s"

    if lmi:
        attempt("as_written", "as written")   # MOSEK
        if clarabel is None or number in clarabel:
            attempt("clarabel", "clarabel")
        else:
            row["clarabel"] = ("not run (--no-clarabel)" if clarabel == set()
                               else "not run (--clarabel: other examples)")
        attempt("tolerances", "slicot")
        variant = "advice"
    else:
        variant = "as written"
    t_dkpy, t_ours = [], []
    d = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        if "dkpy_error" not in row:
            try:
                d = run_dkpy(dkpy, builder, variant, problem, number == 4)
                t_dkpy.append(time.perf_counter() - t0)
            except BaseException as exc:   # noqa: BLE001 (reported)
                _reraise_interrupts(exc)
                row["dkpy_error"] = (f"{_first_line(exc)} after "
                                     f"{time.perf_counter() - t0:.0f} s")
        t0 = time.perf_counter()
        o = run_ours(problem)
        t_ours.append(time.perf_counter() - t0)
    fine = fine_grid(omega)
    # ours with dkpy's budget: as many syntheses as dkpy ran (one run)
    same = run_ours(problem, d["syntheses"]) if d else None
    row.update(variant=variant, t_dkpy=float(np.median(t_dkpy)) if t_dkpy else np.nan,
               t_ours=float(np.median(t_ours)), dkpy=d, ours=o,
               check_dkpy=check_mu(d["N"], blk, omega, fine) if d else None,
               check_ours=check_mu(o["N"], blk, omega, fine),
               same=same, check_same=check_mu(same["N"], blk, omega, fine) if same else None,
               nfine=fine.size)
    return row


def _run_as(r):
    if not r["lmi"]:
        return "as written"
    return (f"as written (MOSEK): {r['as_written']}; LMI synthesis on Clarabel: "
            f"{r['clarabel']}; HinfSynSlicot + the example's SSV tolerances on "
            f"Clarabel: {r['tolerances']}; timed: the examples' advice without "
            "MOSEK (HinfSynSlicot, SsvLmiBisection defaults, the example's n_jobs)")


def table(rows, repeats):
    lines = [
        "| example | dkpy run as | dkpy time s | ours time s | dkpy / ours | "
        "syntheses dkpy / ours | K order dkpy / ours | mu dkpy (own LMI) | "
        "mussv grid dkpy / ours | mussv fine dkpy / ours | ab13md fine dkpy / ours | "
        "max Re(pole) of the closed loop dkpy / ours | ours with dkpy's number of "
        "syntheses: mussv fine (max Re(pole)) | lowest (fine) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d, o, cd, co = r["dkpy"], r["ours"], r["check_dkpy"], r["check_ours"]
        if d is None:
            lines.append(
                f"| {r['number']} {r['title']}, {r['problem']} | {_run_as(r)}: "
                f"**crashed**: {r['dkpy_error']} | - | {r['t_ours']:.2f} | - | "
                f"- / {o['syntheses']} | - / {o['order']} | - | - / {co[0]:.4f} | "
                f"- / {co[1]:.4f} | - / {co[3]:.4f} | - / {co[2]:.2g} | - | "
                "ours (the only result: dkpy crashed) |")
            continue
        stable_d, stable_o = cd[2] < 0, co[2] < 0
        if stable_d and stable_o:
            low = "**ours**" if co[1] < cd[1] else "**dkpy**"
        elif stable_d or stable_o:
            # mu certifies robust performance only for a stable loop
            low = ("**ours** (dkpy's loop unstable)" if stable_o
                   else "**dkpy** (our loop unstable)")
        else:
            low = "neither (both loops unstable)"
        cs = r["check_same"]
        lines.append(
            f"| {r['number']} {r['title']}, {r['problem']} | {_run_as(r)} | "
            f"{r['t_dkpy']:.1f} | {r['t_ours']:.2f} | {r['t_dkpy'] / r['t_ours']:.0f}x | "
            f"{d['syntheses']} / {o['syntheses']} | {d['order']} / {o['order']} | "
            f"{d['mu']:.4f} | {cd[0]:.4f} / {co[0]:.4f} | {cd[1]:.4f} / {co[1]:.4f} | "
            f"{cd[3]:.4f} / {co[3]:.4f} | {cd[2]:.2g} / {co[2]:.2g} | "
            f"{cs[1]:.4f} ({cs[2]:.2g}) | {low} |")
    lines.append("")
    sizes = ", ".join(f"{r['nfine']} for example {r['number']}" for r in rows)
    lines.append(f"Times: median of {repeats} interleaved runs in one process. "
                 f"Fine grid: {FINE}x the design grid's intervals over its range "
                 f"({sizes} points).")
    return "\n".join(lines)


def main(argv):
    repeats = int(argv[argv.index("--repeats") + 1]) if "--repeats" in argv else 3
    only = None
    if "--only" in argv:
        only = {int(x) for x in argv[argv.index("--only") + 1].split(",")}
    out_path = argv[argv.index("--results") + 1] if "--results" in argv else None
    clarabel = None                               # None: every LMI example
    if "--clarabel" in argv:
        clarabel = {int(x) for x in argv[argv.index("--clarabel") + 1].split(",")}
    if "--no-clarabel" in argv:
        clarabel = set()
    try:
        import dkpy
    except ImportError as exc:
        print(INSTALL.format(exe=sys.executable))
        print(f"(import error: {exc})")
        return 1
    import control
    import cvxpy
    from importlib.metadata import version
    print(f"dkpy {version('dkpy')}, cvxpy {version('cvxpy')} (solvers "
          f"{', '.join(cvxpy.installed_solvers())}), control {control.__version__}, "
          f"numpy {np.__version__}, Python {sys.version.split()[0]}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
          f"{os.cpu_count()} CPUs", flush=True)
    rows = []
    for number, title, pname, builder, lmi in _examples(dkpy):
        if only and number not in only:
            continue
        t0 = time.perf_counter()
        try:
            row = side_by_side(dkpy, number, title, pname, builder, lmi, repeats,
                               clarabel)
        except Exception:                       # noqa: BLE001 (reported)
            print(f"example {number} failed:\n{traceback.format_exc()}", flush=True)
            continue
        rows.append(row)
        d, o = row["dkpy"], row["ours"]
        if d is None:
            print(f"example {number} ({title}): dkpy crashed: {row['dkpy_error']} | ours "
                  f"{row['t_ours']:.2f} s mu {o['mu']:.4f}, fine grid mussv "
                  f"{row['check_ours'][1]:.4f}, ab13md {row['check_ours'][3]:.4f}", flush=True)
            continue
        print(f"example {number} ({title}): dkpy {row['t_dkpy']:.1f} s mu {d['mu']:.4f} | "
              f"ours {row['t_ours']:.2f} s mu {o['mu']:.4f} | fine grid mussv dkpy "
              f"{row['check_dkpy'][1]:.4f} ours {row['check_ours'][1]:.4f}, ab13md "
              f"dkpy {row['check_dkpy'][3]:.4f} ours {row['check_ours'][3]:.4f}; "
              f"max Re(pole) dkpy {row['check_dkpy'][2]:.3g} ours {row['check_ours'][2]:.3g} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    if rows:
        text = table(rows, repeats)
        print(text)
        if out_path:
            with open(out_path, "w") as fh:
                fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
