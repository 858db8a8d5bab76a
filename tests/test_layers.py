"""The layer table of fourdof_edu/ARCHITECTURE.md, enforced on the source.

Every module of the package is parsed with ``ast`` (nothing is imported or
run), and every import -- at the top of a module and inside functions -- is
an edge ``importer -> imported``. The tests fail on

* an edge that runs up a layer (a module may import its own layer and the
  layers below it, never one above),
* an import of ``__main__`` (the command line is a leaf: nothing imports it),
* a cycle among the package's modules (a same-layer edge is allowed, a loop
  is not),
* a private name (``_x``) imported from, or read as an attribute of,
  another module of the package (a shared building block gets a public
  name in the module that owns it),
* a third-party dependency used below the layer that may use it
  (ipywidgets/IPython only in the widgets layer, matplotlib from plotting
  up),
* a function-local import that does not say, in a comment on the line or
  the line above, that it defers an optional dependency.

``test_the_checks_can_fail`` plants each kind of bad edge in a copy of a
module and shows that the same checker reports it.
"""
from __future__ import annotations

import ast
import pathlib
import re

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "fourdof_edu"

#: The layer table (ARCHITECTURE.md): a module may import modules of its own
#: layer or of a lower one. Keep the two in step.
LAYERS = {
    1: ["_validate", "_data"],
    2: ["lti", "interconnect", "norms"],
    3: ["weights", "hinf", "mu", "reduce", "fourdof", "uncertainty"],
    4: ["dscale", "dk", "simulate", "diagnosis", "robustness"],
    5: ["plants", "designs", "implementation", "cache"],
    6: ["plotting"],
    7: ["explore", "tradeoff", "exercises", "course_helpers"],
    8: ["widgets", "mutools", "_mutools_mu", "__main__", "__init__"],
}
LAYER_OF = {m: k for k, mods in LAYERS.items() for m in mods}

#: Third-party packages that only some layers may use (lowest layer allowed):
#: no numerics and no plotting code needs a notebook front end.
#: slycot is a test oracle only: no module of the package imports it.
THIRD_PARTY_FLOOR = {"ipywidgets": 7, "IPython": 7, "matplotlib": 6, "slycot": 99}

#: The agreed "numerics" of the brief (they never import plants, designs,
#: plotting, widgets, explore, tradeoff or __main__).
NUMERICS = ["lti", "_validate", "norms", "hinf", "mu", "dscale", "dk", "reduce",
            "robustness", "interconnect", "uncertainty", "weights", "fourdof"]
APPLICATION = ["plants", "designs", "plotting", "widgets", "explore", "tradeoff",
               "__main__"]


def modules():
    return sorted(p.stem for p in PACKAGE.glob("*.py"))


# ----------------------------------------------------------------------------
# the parser
# ----------------------------------------------------------------------------

def _resolve(node: ast.ImportFrom | ast.Import, alias: ast.alias):
    """(package module or None, imported name or None, external top name)."""
    if isinstance(node, ast.Import):
        parts = alias.name.split(".")
        if parts[0] == "fourdof_edu":
            return (parts[1] if len(parts) > 1 else "__init__"), None, None
        return None, None, parts[0]
    mod = node.module or ""
    if node.level:                      # from . import x / from .x import y
        if not mod:
            return alias.name, None, None   # from . import plotting
        return mod.split(".")[0], alias.name, None
    parts = mod.split(".")
    if parts[0] != "fourdof_edu":
        return None, None, parts[0]
    if len(parts) == 1:                 # from fourdof_edu import designs / x
        name = alias.name
        if (PACKAGE / f"{name}.py").exists():
            return name, None, None
        return "__init__", name, None
    return parts[1], alias.name, None


def _has_optional_comment(lines, lineno):
    text = " ".join(lines[max(0, lineno - 2):lineno]).lower()
    return "optional" in text and "#" in text


def edges(source: str, name: str):
    """Every import of ``source`` (module ``name``) as a list of dicts."""
    tree = ast.parse(source)
    lines = source.splitlines()
    found = []

    def visit(node, local):
        for child in ast.iter_child_nodes(node):
            inner = local or isinstance(child, (ast.FunctionDef,
                                                ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for alias in child.names:
                    target, imported, external = _resolve(child, alias)
                    found.append(dict(importer=name, target=target,
                                      name=imported, external=external,
                                      line=child.lineno, local=local,
                                      optional=_has_optional_comment(lines, child.lineno),
                                      bound=alias.asname or alias.name.split(".")[0]))
            visit(child, inner)

    visit(tree, False)
    # attribute access to a private name of an imported package module,
    # e.g. ``from fourdof_edu import norms; norms._balanced``
    module_names = {e["bound"]: e["target"] for e in found
                    if e["target"] and e["name"] is None}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in module_names and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            found.append(dict(importer=name, target=module_names[node.value.id],
                              name=node.attr, external=None, line=node.lineno,
                              local=False, optional=False, bound=None,
                              attribute=True))
    return found


def problems(source: str, name: str):
    """Every violation of the layer rules in one module's source."""
    out = []
    own = LAYER_OF.get(name)
    if own is None:
        return [f"{name}.py: not in the layer table (add it to ARCHITECTURE.md "
                "and LAYERS)"]
    for e in edges(source, name):
        where = f"{name}.py:{e['line']}"
        t = e["target"]
        if e["external"]:
            floor = THIRD_PARTY_FLOOR.get(e["external"])
            if floor and own < floor:
                out.append(f"{where}: imports {e['external']} (allowed from layer "
                           f"{floor} up, {name} is layer {own})" if floor < 99 else
                           f"{where}: imports {e['external']} (a test oracle only)")
        elif t is not None and t != name:
            if t == "__main__":
                out.append(f"{where}: imports __main__ (nothing imports the CLI)")
            elif t not in LAYER_OF:
                out.append(f"{where}: imports {t}, which is not in the layer table")
            elif LAYER_OF[t] > own and name != "__init__":
                out.append(f"{where}: {name} (layer {own}) imports {t} "
                           f"(layer {LAYER_OF[t]}): up a layer")
            if e["name"] and e["name"].startswith("_") and not e["name"].startswith("__"):
                out.append(f"{where}: uses the private name {t}.{e['name']} "
                           "across modules (give the building block a public name)")
        if e["local"] and not e["optional"]:
            what = e["external"] or f"fourdof_edu.{t}"
            out.append(f"{where}: function-local import of {what} without a "
                       "comment saying which optional dependency it defers")
    return list(dict.fromkeys(out))     # one line per problem, in order


def graph():
    g = {}
    for m in modules():
        src = (PACKAGE / f"{m}.py").read_text()
        g[m] = {e["target"] for e in edges(src, m)
                if e["target"] and e["target"] != m and e["target"] != "__init__"}
    return g


def cycles(g):
    """Strongly connected components with more than one module."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in g:
        if v not in index:
            strong(v)
    return out


# ----------------------------------------------------------------------------
# the tests
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", modules())
def test_module_respects_the_layers(name):
    source = (PACKAGE / f"{name}.py").read_text()
    found = problems(source, name)
    assert not found, "\n".join(found)


def test_every_module_is_in_the_table_and_the_table_has_no_ghosts():
    present = set(modules())
    listed = set(LAYER_OF)
    assert present <= listed, f"modules missing from the layer table: {present - listed}"
    # modules planned in the table but not (yet) in the package are allowed
    # only if they are named in issue 16 (dscale, explore) or cache
    assert listed - present <= {"dscale", "explore", "cache"}


def test_the_table_matches_the_architecture_document():
    doc = (PACKAGE / "ARCHITECTURE.md").read_text()
    for layer, mods in LAYERS.items():
        row = re.search(rf"^\|\s*{layer}\s*\|([^|]*)\|", doc, re.MULTILINE)
        assert row, f"layer {layer} has no row in ARCHITECTURE.md"
        names = set(re.findall(r"`([\w_]+)`", row.group(1)))
        assert names == set(mods), (layer, names ^ set(mods))


def test_no_import_cycles():
    assert cycles(graph()) == []


def test_numerics_never_import_the_application():
    g = graph()
    for m in NUMERICS:
        assert not g.get(m, set()) & set(APPLICATION), (m, g[m] & set(APPLICATION))
    assert "widgets" not in g.get("plotting", set())
    assert not any("__main__" in deps for deps in g.values())


PLANTED = [
    ("norms", "from fourdof_edu import plants\n", "up a layer"),
    ("hinf", "def f():\n    from .designs import build  # lazy\n", "up a layer"),
    ("plotting", "from fourdof_edu.widgets import weight_explorer\n", "up a layer"),
    ("implementation", "from fourdof_edu.__main__ import main\n", "imports __main__"),
    ("reduce", "from fourdof_edu.norms import _axis_tolerance\n", "private name"),
    ("mutools", "from fourdof_edu import norms\nx = norms._norm1\n", "private name"),
    ("dk", "import ipywidgets\n", "imports ipywidgets"),
    ("simulate", "import matplotlib.pyplot as plt\n", "imports matplotlib"),
    ("lti", "def f():\n    import scipy.signal\n", "function-local import"),
    ("norms", "def f():\n    import slycot  # optional\n", "test oracle only"),
]


@pytest.mark.parametrize("module, line, message", PLANTED)
def test_the_checks_can_fail(module, line, message):
    """The checker reports each planted edge (and did not before)."""
    source = (PACKAGE / f"{module}.py").read_text()
    before = [p for p in problems(source, module) if message in p]
    planted = source + "\n\n" + line
    after = [p for p in problems(planted, module) if message in p]
    assert len(after) == len(before) + 1, after


def test_an_optional_dependency_may_be_imported_late():
    src = ("def f():\n"
           "    # joblib is optional: deferred until a cache is used\n"
           "    import joblib\n")
    assert problems(src, "cache") == []


def test_a_planted_cycle_is_found():
    g = graph()
    g["lti"] = set(g["lti"]) | {"hinf"}        # hinf imports norms -> ... -> lti
    g["norms"] = set(g["norms"]) | {"lti"}
    g["hinf"] = set(g["hinf"]) | {"norms"}
    assert cycles(g)


# ----------------------------------------------------------------------------
# slycot is a test oracle only: every numerics module works without it
# ----------------------------------------------------------------------------

#: A small representative call of each numerics module (layers 1-4), and of
#: the mu-Tools porting layer; run in one subprocess in which ``import
#: slycot`` fails.
WITHOUT_SLYCOT = {
    "_validate": "from fourdof_edu._validate import freqresp, lower_lft\n"
                 "G = freqresp(control.ss(-1, 1, 1, 0), [0.0, 1.0])\n"
                 "assert abs(G[0, 0, 0] - 1) < 1e-12\n"
                 "lower_lft(P, control.ss([], [], [], [[-1.0]]), 1, 1)\n",
    "_data": "from fourdof_edu._data import data_path\n",
    "lti": "from fourdof_edu.lti import zp2sys, nd2sys, daug\n"
           "daug(zp2sys([-1], [-10], 6000), nd2sys(1, [1, 1]))\n",
    "interconnect": "from fourdof_edu.interconnect import sysic\n"
                    "sysic({'G': control.tf([1], [1, 1])}, '[r; u]', '[r; r - G; G]', {'G': '[u]'})\n",
    "norms": "from fourdof_edu.norms import hinfnorm, h2norm\n"
             "G = control.ss([[-1, 2], [0, -3]], [[1], [1]], [[1, 0]], [[0]])\n"
             "hinfnorm(G); h2norm(G)\n",
    "weights": "from fourdof_edu.weights import makeweight, bandpass\nmakeweight(10, 1, 0.1)\n",
    "hinf": "from fourdof_edu.hinf import hinfsyn, h2syn\n"
            "assert abs(hinfsyn(P, 1, 1, tol=1e-2).gamma - 5 ** 0.5) < 0.05\n"
            "h2syn(control.ss([[1.0]], [[1.0, 0, 1]], [[1.0], [0], [1]],"
            " [[0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]]), 1, 1)\n",
    "mu": "from fourdof_edu.mu import mussv\n"
          "r = mussv(np.array([[1.0, 2.0], [0.5, 1.0]]), [[1, 1], [1, 1]])\n"
          "assert r.lower <= r.upper * (1 + 1e-9)\n",
    "reduce": "from fourdof_edu.reduce import balred, hankel_singular_values\n"
              "G = control.ss(np.diag([-1.0, -2, -30]), np.ones((3, 1)), np.ones((1, 3)), 0)\n"
              "balred(G, 1); hankel_singular_values(G)\n",
    "fourdof": "from fourdof_edu.fourdof import FourDOF, closed_loop_maps\n"
               "K = FourDOF(control.ss([], [], [], [[0, 0], [0, -1.0]]), 1, 1, 1, 1)\n"
               "closed_loop_maps(control.ss(-1, 1, 1, 0), K)\n",
    "uncertainty": "from fourdof_edu.uncertainty import lft, input_multiplicative\n"
                   "lft(input_multiplicative(control.ss(-1, 1, 1, 0), 0.1), 0.5)\n",
    "dscale": "from fourdof_edu import dscale\n"
              "w = np.logspace(-1, 1, 20)\n"
              "dscale.fit_dscale(w, np.abs((1j * w + 2) / (1j * w + 0.5)), 1)\n",
    "dk": "from fourdof_edu.dk import dkiter, fit_dscale\n"
          "Pd = control.ss([[-1.0]], [[1.0, 0.5, 1.0]], [[1.0], [1.0], [1.0]],"
          " [[0, 0, 0.1], [0, 0, 0.1], [0, 1.0, 0]])\n"
          "dkiter(Pd, 1, 1, [[1, 1], [1, 1]], np.logspace(-2, 2, 20), iterations=1, order=1)\n",
    "simulate": "from fourdof_edu.simulate import simulate, Scenario\n"
                "from fourdof_edu.fourdof import FourDOF\n"
                "K = FourDOF(control.ss([], [], [], [[0, 0], [0, -1.0]]), 1, 1, 1, 1)\n"
                "simulate(control.ss(-1, 1, 1, 0), K, Scenario(t_end=1.0, dt=0.5))\n",
    "diagnosis": "from fourdof_edu.diagnosis import observer_gain\n"
                 "observer_gain(control.ss([[0, 1], [-1, -1]], [[0], [1]], [[1, 0]], 0))\n",
    "mutools": "from fourdof_edu.mutools import *\n"
               "G = daug(zp2sys([-1], [-10], 6000), nd2sys(1, [1, 1]))\n"
               "G = madd(mmult(G, minv(madd(G, np.eye(2)))), np.eye(2))\n"
               "szeros(mmult(np.ones((1, 2)), G, np.ones((2, 1))))\n"
               "frsp(sel(G, [1], ':'), np.logspace(-2, 2, 5))\n"
               "k, g, gfin, *_ = hinfsyn(pck([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],"
               " [[1, 0], [0, 1.0], [1, 0]]), 1, 1, 1, 10, 0.01)\n",
    "robustness": "from fourdof_edu.robustness import real_stability_margin\n"
                  "s = control.tf('s'); L = 2 / (s + 1) ** 3\n"
                  "m = real_stability_margin(control.ss(-L / (1 + L)), [[-1, 0]], [0.1, 1, 10])\n"
                  "assert abs(m.margin - 1.5) < 1e-6\n",
}

_RUNNER = '''
import json, traceback
import numpy as np, control
P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
               [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
results = {}
for name, code in SNIPPETS.items():
    try:
        exec(code, {"np": np, "control": control, "P": P})
        results[name] = "ok"
    except Exception:
        results[name] = traceback.format_exc(limit=4)
results["slycot imported"] = sys.modules.get("slycot") is not None
print(json.dumps(results))
'''


def _numerics_present():
    return [m for m in LAYER_OF if (LAYER_OF[m] <= 4 or m == "mutools")
            and (PACKAGE / f"{m}.py").exists()]


@pytest.fixture(scope="module")
def slycot_free_results():
    import json
    from conftest import run_without_slycot
    snippets = {m: WITHOUT_SLYCOT[m] for m in _numerics_present()}
    out = run_without_slycot(f"SNIPPETS = {snippets!r}\n" + _RUNNER)
    return json.loads(out.strip().splitlines()[-1])


def test_every_numerics_module_has_a_slycot_free_call():
    assert set(_numerics_present()) <= set(WITHOUT_SLYCOT)


@pytest.mark.parametrize("module", _numerics_present())
def test_numerics_run_without_slycot(module, slycot_free_results):
    assert slycot_free_results["slycot imported"] is False
    assert slycot_free_results[module] == "ok", slycot_free_results[module]


def test_the_slycot_block_can_fail():
    """The subprocess really cannot import slycot (so the check above can fail)."""
    from conftest import run_without_slycot
    with pytest.raises(pytest.fail.Exception, match="ImportError|ModuleNotFoundError"):
        run_without_slycot("import slycot\n")


# ----------------------------------------------------------------------------
# readable functions: no function longer than about 120 lines of code
# ----------------------------------------------------------------------------

MAX_CODE_LINES = 120
#: Essential algorithms allowed to be longer, each with its reason.
ESSENTIAL: dict[str, str] = {}


def _long_functions(source):
    tree, lines = ast.parse(source), source.splitlines()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0]
            docstring = (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                         and isinstance(first.value.value, str))
            start = first.end_lineno + 1 if docstring else first.lineno
            code = [t for t in lines[start - 1:node.end_lineno]
                    if t.strip() and not t.strip().startswith("#")]
            if len(code) > MAX_CODE_LINES:
                yield node.name, node.lineno, len(code)


@pytest.mark.parametrize("name", modules())
def test_functions_are_short(name):
    long = [f"{name}.py:{line} {func}: {n} lines of code (at most {MAX_CODE_LINES}; "
            "move argument checks into a _check_*_args helper and steps into "
            "functions of their own)"
            for func, line, n in _long_functions((PACKAGE / f"{name}.py").read_text())
            if f"{name}.{func}" not in ESSENTIAL]
    assert not long, "\n".join(long)


def test_a_long_function_is_found():
    body = "".join(f"    x{k} = {k}\n" for k in range(MAX_CODE_LINES + 1))
    assert list(_long_functions(f'def f():\n    """doc"""\n{body}'))
    assert not list(_long_functions(f"def f():\n{body[:-len('    x120 = 120')-1]}"))
