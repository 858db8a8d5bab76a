"""The layer table of fourdof_edu/ARCHITECTURE.md, enforced on the source.

Every module of the package is parsed with ``ast`` (nothing is imported or
run), and every import -- at the top of a module, inside functions, and
through ``importlib.import_module``/``__import__`` -- is an edge
``importer -> imported``. The tests fail on

* an edge that runs up a layer (a module may import its own layer and the
  layers below it, never one above),
* an import of ``__main__`` (the command line is a leaf: nothing imports it),
* a dynamic import whose module name is not a string constant (the test
  could not see the edge),
* a cycle among the package's modules (a same-layer edge is allowed, a loop
  is not),
* a private name (``_x``) imported from, or read as an attribute of,
  another module of the package, also through a chain
  (``fourdof_edu.mu._y``, ``import fourdof_edu.dk as d; d._x``) or
  ``getattr(module, "_x")`` (a shared building block gets a public name in
  the module that owns it),
* a third-party dependency used outside its home: ipywidgets and IPython
  only in ``widgets`` (the notebook front end), matplotlib from the
  plotting layer up, slycot nowhere (a test oracle),
* a function-local import (an import in a class body counts as one)
  without the comment ``# optional dependency: NAME`` (on its line or the
  line above) naming the package it imports,
  where NAME really is optional: in one of pyproject's extras (or a
  requirement of one, as IPython of ipywidgets), not a core dependency,
* an allowance that is no longer used (a ghost): a module in the table that
  is not in the package, an ``ESSENTIAL`` long function that is gone or
  short, a third-party home that no longer imports the package, a
  third-party floor (``THIRD_PARTY_FLOOR``) that no module at or above it
  uses.

``test_the_checks_can_fail`` plants each kind of bad edge in a copy of a
module and shows that the same checker reports it.
"""
from __future__ import annotations

import ast
import functools
import importlib.metadata
import pathlib
import re
import tomllib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "fourdof_edu"
PYPROJECT = PACKAGE.parent / "pyproject.toml"

#: The layer table (ARCHITECTURE.md): a module may import modules of its own
#: layer or of a lower one. Keep the two in step.
LAYERS = {
    1: ["_validate", "_data"],
    2: ["lti", "interconnect", "norms"],
    3: ["weights", "hinf", "mu", "reduce", "fourdof", "uncertainty"],
    4: ["dscale", "dk", "simulate", "diagnosis", "robustness"],
    5: ["plants", "designs", "implementation", "cache"],
    6: ["plotting"],
    7: ["explore", "exercises", "course_helpers"],
    8: ["widgets", "tradeoff", "mutools", "_mutools_mu", "__main__", "__init__"],
}
LAYER_OF = {m: k for k, mods in LAYERS.items() for m in mods}

#: Third-party packages that only some layers may use (lowest layer allowed).
THIRD_PARTY_FLOOR = {"matplotlib": 6}
#: Third-party packages that only the named modules may import: the notebook
#: front end lives in one module; slycot is a test oracle only.
THIRD_PARTY_HOME = {"ipywidgets": {"widgets"}, "IPython": {"widgets"}, "slycot": set()}

#: The agreed "numerics" of the brief (they never import plants, designs,
#: plotting, widgets, explore, tradeoff or __main__).
NUMERICS = ["lti", "_validate", "norms", "hinf", "mu", "dscale", "dk", "reduce",
            "robustness", "interconnect", "uncertainty", "weights", "fourdof"]
APPLICATION = ["plants", "designs", "plotting", "widgets", "explore", "tradeoff",
               "__main__"]

#: The one form of the comment that lets an import stay inside a function.
OPTIONAL_COMMENT = re.compile(r"#\s*optional dependency:\s*([A-Za-z_][\w.-]*)")


def modules():
    return sorted(p.stem for p in PACKAGE.glob("*.py"))


# ----------------------------------------------------------------------------
# which dependencies are optional (pyproject.toml)
# ----------------------------------------------------------------------------

def _dist(name: str) -> str:
    """A normalised distribution name (PEP 503), extras and versions cut."""
    name = re.match(r"\s*([A-Za-z0-9_.-]+)", name).group(1)
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirements(dist: str) -> set[str]:
    """What an installed distribution needs (without its own extras)."""
    try:
        reqs = importlib.metadata.requires(dist) or []
    except importlib.metadata.PackageNotFoundError:
        return set()
    return {_dist(r) for r in reqs if "extra ==" not in r}


def dependency_kinds(pyproject: dict | None = None):
    """(core, optional): normalised distribution names from pyproject.

    Optional: the packages of the extras other than ``test`` (the test tools
    are not the library's), and what those packages themselves require
    (IPython comes with ipywidgets), minus the core dependencies.
    """
    pyproject = pyproject or tomllib.loads(PYPROJECT.read_text())
    project = pyproject["project"]
    core = {_dist(d) for d in project["dependencies"]}
    direct = {_dist(d) for extra, deps in project.get("optional-dependencies", {}).items()
              if extra != "test" for d in deps} - {_dist(project["name"])}
    optional = set(direct)
    for d in direct:
        optional |= _requirements(d)
    return core, optional - core


# ----------------------------------------------------------------------------
# the parser
# ----------------------------------------------------------------------------

def _resolve(node: ast.ImportFrom | ast.Import, alias: ast.alias):
    """(package module or None, imported name or None, external top name)."""
    if isinstance(node, ast.Import):
        return _resolve_dotted(alias.name)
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


def _resolve_dotted(name: str, package: str | None = None):
    """A module name as ``import`` or ``import_module`` sees it."""
    if name.startswith(".") and package and package.split(".")[0] == "fourdof_edu":
        name = "fourdof_edu" + (name if name != "." else "")
    parts = name.split(".")
    if parts[0] == "fourdof_edu":
        return (parts[1] if len(parts) > 1 and parts[1] else "__init__"), None, None
    return None, None, parts[0]


def _optional_named(lines, lineno):
    """The dependency named by ``# optional dependency: NAME`` (line or above)."""
    for text in (lines[lineno - 1], lines[lineno - 2] if lineno > 1 else ""):
        m = OPTIONAL_COMMENT.search(text)
        if m:
            return m.group(1)
    return None


def _is_private(attr: str) -> bool:
    return attr.startswith("_") and not attr.startswith("__")


def edges(source: str, name: str):
    """Every import of ``source`` (module ``name``) as a list of dicts.

    Besides imports: dynamic imports (``importlib.import_module``,
    ``__import__``; ``dynamic`` set when the name is not a constant) and
    private attributes read from package modules (``attribute`` set).
    """
    return [dict(e) for e in _edges(source, name)]


@functools.lru_cache(maxsize=None)
def _edges(source: str, name: str):
    """:func:`edges`, parsed once per source (the tests ask many times)."""
    tree = ast.parse(source)
    lines = source.splitlines()
    found = []
    # names bound to importlib.import_module / the importlib module, found
    # first (anywhere in the module), so the order of the statements and the
    # form of the import do not matter: ``import importlib``, ``import
    # importlib.util`` / ``importlib.metadata`` (both bind ``importlib``),
    # ``import importlib as il``, ``from importlib import import_module``
    import_module_names, importlib_names = {"__import__"}, set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname is None and alias.name.split(".")[0] == "importlib":
                    importlib_names.add("importlib")
                elif alias.name == "importlib":
                    importlib_names.add(alias.asname)
        elif isinstance(node, ast.ImportFrom) and node.module == "importlib" and not node.level:
            for alias in node.names:
                if alias.name == "import_module":
                    import_module_names.add(alias.asname or alias.name)

    def record(line, local, target, imported, external, bound, **extra):
        found.append(dict(importer=name, target=target, name=imported,
                          external=external, line=line, local=local,
                          optional=_optional_named(lines, line), bound=bound, **extra))

    def dynamic(call, local):
        func = call.func
        is_dynamic = ((isinstance(func, ast.Name) and func.id in import_module_names)
                      or (isinstance(func, ast.Attribute) and func.attr == "import_module"
                          and isinstance(func.value, ast.Name)
                          and func.value.id in importlib_names))
        if not is_dynamic:
            return
        args = call.args
        if args and isinstance(args[0], ast.Constant) and isinstance(args[0].value, str):
            package = (args[1].value if len(args) > 1 and isinstance(args[1], ast.Constant)
                       else None)
            target, _, external = _resolve_dotted(args[0].value, package)
            record(call.lineno, local, target, None, external, None)
        else:
            record(call.lineno, local, None, None, None, None, dynamic=True)

    def visit(node, local):
        for child in ast.iter_child_nodes(node):
            # a class body is treated like a function body: an import there
            # is not at the top of the module (``class A: import x`` binds
            # ``A.x`` and hides the dependency just as a function would)
            inner = local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                ast.Lambda, ast.ClassDef))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for alias in child.names:
                    target, imported, external = _resolve(child, alias)
                    if isinstance(child, ast.Import) and alias.asname is None:
                        bound = alias.name.split(".")[0]
                        if target:              # import fourdof_edu.mu binds the package
                            target_bound = "__init__"
                        else:
                            target_bound = None
                    else:
                        bound = alias.asname or alias.name
                        target_bound = target if imported is None else None
                    record(child.lineno, local, target, imported, external, bound,
                           module_bound=target_bound)
            elif isinstance(child, ast.Call):
                dynamic(child, local)
            visit(child, inner)

    visit(tree, False)
    # attribute access to a private name of an imported package module, also
    # through the package (``fourdof_edu.mu._y``) or getattr(module, "_y")
    bound = {e["bound"]: e["module_bound"] for e in found if e.get("module_bound")}

    def module_of(node):
        if isinstance(node, ast.Name):
            return bound.get(node.id)
        if isinstance(node, ast.Attribute):
            inner = module_of(node.value)
            if inner == "__init__" and (PACKAGE / f"{node.attr}.py").exists():
                return node.attr
        return None

    def private(line, target, attr):
        if target != name:
            found.append(dict(importer=name, target=target, name=attr, external=None,
                              line=line, local=False, optional=None, bound=None,
                              attribute=True))

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            target = module_of(node.value)
            if target and not (target == "__init__"
                               and (PACKAGE / f"{node.attr}.py").exists()):
                private(node.lineno, target, node.attr)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id == "getattr" and len(node.args) >= 2
              and isinstance(node.args[1], ast.Constant)
              and isinstance(node.args[1].value, str) and _is_private(node.args[1].value)):
            target = module_of(node.args[0])
            if target:
                private(node.lineno, target, node.args[1].value)
    return tuple(found)


def problems(source: str, name: str, kinds=None):
    """Every violation of the layer rules in one module's source."""
    out = []
    own = LAYER_OF.get(name)
    if own is None:
        return [f"{name}.py: not in the layer table (add it to ARCHITECTURE.md "
                "and LAYERS)"]
    core, optional = kinds or dependency_kinds()
    for e in edges(source, name):
        where = f"{name}.py:{e['line']}"
        t = e["target"]
        if e.get("dynamic"):
            out.append(f"{where}: a dynamic import whose module name is not a string "
                       "constant (the layer test cannot see the edge: import it by name)")
            continue
        if e["external"]:
            floor = THIRD_PARTY_FLOOR.get(e["external"])
            home = THIRD_PARTY_HOME.get(e["external"])
            if floor and own < floor:
                out.append(f"{where}: imports {e['external']} (allowed from layer "
                           f"{floor} up, {name} is layer {own})")
            if home is not None and name not in home:
                out.append(f"{where}: imports {e['external']} ("
                           + (f"only {', '.join(sorted(home))} may: move the code there)"
                              if home else "a test oracle only)"))
        elif t is not None and t != name:
            if t == "__main__":
                out.append(f"{where}: imports __main__ (nothing imports the CLI)")
            elif t not in LAYER_OF:
                out.append(f"{where}: imports {t}, which is not in the layer table")
            elif LAYER_OF[t] > own and name != "__init__":
                out.append(f"{where}: {name} (layer {own}) imports {t} "
                           f"(layer {LAYER_OF[t]}): up a layer")
            if e["name"] and _is_private(e["name"]):
                out.append(f"{where}: uses the private name {t}.{e['name']} "
                           "across modules (give the building block a public name)")
        if e["local"]:
            out.extend(_local_import_problems(e, where, core, optional))
    return list(dict.fromkeys(out))     # one line per problem, in order


def _local_import_problems(e, where, core, optional):
    """A function-local import is allowed only to defer an optional dependency."""
    what = e["external"] or f"fourdof_edu.{e['target']}"
    named = e["optional"]
    if e["external"] is None:
        return [f"{where}: function-local import of {what} (the package's own "
                "modules are imported at the top)"]
    if named is None:
        return [f"{where}: function-local import of {what} without the comment "
                f"'# optional dependency: {what}' (import it at the top unless it "
                "defers an optional dependency)"]
    if _dist(named) != _dist(what):
        return [f"{where}: function-local import of {what}, but its comment names "
                f"the optional dependency {named}"]
    if _dist(what) in core or _dist(what) not in optional:
        return [f"{where}: function-local import of {what} says it is an optional "
                f"dependency, but {what} is "
                + ("a core dependency in pyproject.toml" if _dist(what) in core else
                   "in none of pyproject.toml's extras (nor required by one)")
                + ": import it at the top"]
    return []


def graph():
    return {m: set(deps) for m, deps in _graph().items()}


@functools.lru_cache(maxsize=1)
def _graph():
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
def test_module_respects_the_layers(name, kinds):
    source = (PACKAGE / f"{name}.py").read_text()
    found = problems(source, name, kinds)
    assert not found, "\n".join(found)


def test_every_module_is_in_the_table_and_the_table_has_no_ghosts():
    present = set(modules())
    listed = set(LAYER_OF)
    assert present <= listed, f"modules missing from the layer table: {present - listed}"
    assert listed <= present, f"the layer table lists modules that do not exist: {listed - present}"


def ghost_allowances(sources: dict[str, str], essential: dict[str, str],
                     floor: dict[str, int] | None = None):
    """Allowances that nothing uses any more.

    ``sources`` maps module names to their source. A ghost is a module in
    the layer table that is not in ``sources``, an ``essential`` entry
    (``module.function``) that is not a function longer than
    ``MAX_CODE_LINES`` there, a module named as the home of a third-party
    package (``THIRD_PARTY_HOME``) that does not import it, or a package of
    ``floor`` (default ``THIRD_PARTY_FLOOR``) that no module of the allowed
    layers imports (the floor then guards nothing: drop it, or the package
    moved below it and another check failed first).
    """
    floor = THIRD_PARTY_FLOOR if floor is None else floor
    out = [f"layer table: {m} does not exist" for m in sorted(set(LAYER_OF) - set(sources))]
    for key in essential:
        module, _, func = key.partition(".")
        long = {f for f, _, _ in _long_functions(sources.get(module, ""))}
        if func not in long:
            out.append(f"ESSENTIAL: {key} is not a function longer than "
                       f"{MAX_CODE_LINES} lines of code (any more): drop the entry")
    for package, homes in THIRD_PARTY_HOME.items():
        for home in homes:
            used = {e["external"] for e in edges(sources.get(home, ""), home)}
            if package not in used:
                out.append(f"THIRD_PARTY_HOME: {home} does not import {package}: "
                           "drop it from the allowed homes")
    for package, lowest in floor.items():
        users = [m for m, src in sources.items()
                 if LAYER_OF.get(m, 0) >= lowest
                 and package in {e["external"] for e in edges(src, m)}]
        if not users:
            out.append(f"THIRD_PARTY_FLOOR: no module of layer {lowest} or above "
                       f"imports {package}: drop the entry")
    return out


def _sources():
    return {m: (PACKAGE / f"{m}.py").read_text() for m in modules()}


def test_every_allowance_is_used():
    assert ghost_allowances(_sources(), ESSENTIAL) == []


def test_a_ghost_allowance_is_found():
    sources = _sources()
    assert ghost_allowances(sources, {"hinf.no_such_function": "planted"})
    assert ghost_allowances(sources, {"hinf.hinfsyn": "planted: short enough"})
    del sources["cache"]
    assert any("cache does not exist" in g for g in ghost_allowances(sources, {}))
    sources = _sources()
    sources["widgets"] = "import math\n"
    assert any("widgets does not import ipywidgets" in g
               for g in ghost_allowances(sources, {}))
    # a floor nothing uses: a package no module imports, and matplotlib once
    # no module of the plotting layer or above imports it
    sources = _sources()
    assert ghost_allowances(sources, {}, {"matplotlib": 6}) == []
    assert any("imports dask: drop the entry" in g
               for g in ghost_allowances(sources, {}, {"dask": 3}))
    for m, src in list(sources.items()):
        if "matplotlib" in {e["external"] for e in edges(src, m)}:
            sources[m] = "import math\n"
    assert any("imports matplotlib: drop the entry" in g
               for g in ghost_allowances(sources, {}, {"matplotlib": 6}))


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
    # private names through attribute chains and getattr
    ("widgets", "from fourdof_edu import dk\nx = dk._x\n", "private name"),
    ("widgets", "import fourdof_edu\nx = fourdof_edu.mu._y\n", "private name"),
    ("widgets", "import fourdof_edu.mu\nx = fourdof_edu.mu._y\n", "private name"),
    ("widgets", "import fourdof_edu.dk as d\nx = d._x\n", "private name"),
    ("widgets", "from . import dk\nx = getattr(dk, '_x')\n", "private name"),
    ("widgets", "import fourdof_edu\nx = fourdof_edu._hidden\n", "private name"),
    # imports through importlib and __import__
    ("norms", "import importlib\nm = importlib.import_module('fourdof_edu.plants')\n",
     "up a layer"),
    ("norms", "from importlib import import_module\nm = import_module('.designs', "
     "'fourdof_edu')\n", "up a layer"),
    ("norms", "m = __import__('fourdof_edu.widgets')\n", "up a layer"),
    # importlib bound by a submodule import (``import importlib.metadata``
    # binds ``importlib``, as in __main__), also when imported after the call
    ("norms", "import importlib.util\nm = importlib.import_module('fourdof_edu.plants')\n",
     "up a layer"),
    ("norms", "import importlib.metadata\nm = importlib.import_module('fourdof_edu.designs')\n",
     "up a layer"),
    ("norms", "def f():\n    return importlib.import_module('fourdof_edu.plants')\n"
     "import importlib.metadata\n", "up a layer"),
    ("implementation", "import importlib.metadata\nm = importlib.import_module('fourdof_edu.__main__')\n",
     "imports __main__"),
    ("hinf", "import importlib as il\ndef f(name):\n    return il.import_module(name)\n",
     "dynamic import"),
    ("dk", "import importlib\nw = importlib.import_module('ipywidgets')\n",
     "imports ipywidgets"),
    # third-party homes
    ("dk", "import ipywidgets\n", "imports ipywidgets"),
    ("tradeoff", "def f():\n    import ipywidgets  # optional dependency: ipywidgets\n",
     "imports ipywidgets"),
    ("explore", "from IPython.display import display\n", "imports IPython"),
    ("simulate", "import matplotlib.pyplot as plt\n", "imports matplotlib"),
    ("norms", "def f():\n    import slycot  # optional dependency: slycot\n",
     "test oracle only"),
    # function-local imports: only "# optional dependency: NAME", NAME optional
    ("lti", "def f():\n    import scipy.signal\n", "function-local import"),
    ("lti", "def f():\n    import scipy.signal  # optional\n", "function-local import"),
    ("lti", "def f():\n    import dask  # optional, deferred\n", "function-local import"),
    ("lti", "def f():\n    # optional dependency: scipy\n    import scipy.signal\n",
     "a core dependency"),
    ("lti", "def f():\n    import json  # optional dependency: json\n",
     "in none of pyproject.toml's extras"),
    ("lti", "def f():\n    import dask  # optional dependency: ipywidgets\n",
     "its comment names"),
    ("lti", "def f():\n    import pytest  # optional dependency: pytest\n",
     "in none of pyproject.toml's extras"),
    ("plotting", "def f():\n    from fourdof_edu import norms  # optional dependency: norms\n",
     "the package's own modules"),
    # a class body is like a function body: no hidden imports there
    ("lti", "class A:\n    import scipy.signal\n", "function-local import"),
    ("hinf", "class A:\n    from fourdof_edu import norms\n", "the package's own modules"),
    ("hinf", "class A:\n    def f(self):\n        pass\n    import json\n",
     "function-local import"),
]


@pytest.fixture(scope="module")
def kinds():
    return dependency_kinds()


@pytest.mark.parametrize("module, line, message", PLANTED)
def test_the_checks_can_fail(module, line, message, kinds):
    """The checker reports each planted edge (and did not before)."""
    source = (PACKAGE / f"{module}.py").read_text()
    before = [p for p in problems(source, module, kinds) if message in p]
    planted = source + "\n\n" + line
    after = [p for p in problems(planted, module, kinds) if message in p]
    assert len(after) == len(before) + 1, after


def test_an_optional_dependency_may_be_imported_late(kinds):
    src = ("def f():\n"
           "    # optional dependency: dask (tradeoff maps on a cluster)\n"
           "    import dask\n"
           "def g():\n"
           "    from IPython.display import display  # optional dependency: IPython\n")
    assert problems(src, "widgets", kinds) == []


def test_the_optional_dependencies_come_from_pyproject(kinds):
    core, optional = kinds
    assert {"numpy", "scipy", "control", "matplotlib", "joblib"} <= core
    assert {"ipywidgets", "jupyterlab", "dask"} <= optional
    assert "ipython" in optional        # required by ipywidgets
    assert not optional & core
    assert not {"slycot", "pytest", "hypothesis"} & optional   # test tools only
    # a planted pyproject moves a package between the kinds
    planted = {"project": {"name": "x", "dependencies": ["dask>=1"],
                           "optional-dependencies": {"course": ["ipywidgets"],
                                                     "test": ["numpy"]}}}
    core, optional = dependency_kinds(planted)
    assert "dask" in core and "dask" not in optional and "numpy" not in optional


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
    "dk": "from fourdof_edu.dk import dkiter\n"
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


#: ``pytest -m "not slycot" --collect-only`` of a folder, as on a machine
#: without slycot (the preamble of ``run_without_slycot``). pyproject's
#: addopts (doctests, nbval) and assertion rewriting are off: they do not
#: change whether a module imports, and cost a good part of the time.
_COLLECT = """
import sys, pytest
rc = pytest.main(["--collect-only", "-q", "-m", "not slycot", "-o", "addopts=",
                  "-p", "no:cacheprovider", "-p", "no:nbval", "--assert=plain",
                  *{extra!r}, {folder!r}])
print("RC", int(rc))
"""


def _collect_without_slycot(folder, *extra):
    """(exit code, output) of the slycot-free collection of ``folder``."""
    import os
    import subprocess
    import sys
    from conftest import BLOCK_SLYCOT
    code = BLOCK_SLYCOT + _COLLECT.format(folder=str(folder), extra=list(extra))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, cwd=folder,
                         env=dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg"))
    rc = re.search(r"^RC (\d+)$", out.stdout, re.MULTILINE)
    assert rc, out.stdout[-3000:] + out.stderr[-3000:]
    return int(rc.group(1)), out.stdout


@pytest.mark.slow          # a fresh interpreter imports every test module (~9 s CPU)
def test_the_suite_collects_without_slycot():
    """Every test module imports on a machine without slycot, and the tests
    that need the oracle are deselected by ``-m "not slycot"``."""
    rc, out = _collect_without_slycot(pathlib.Path(__file__).resolve().parent)
    assert rc == 0, ("collection fails without slycot (take the `slycot` fixture "
                     "instead of a top-level import):\n" + out[-3000:])
    assert re.search(r"\d+ deselected", out), out[-500:]


def test_a_top_level_slycot_import_fails_the_collection(tmp_path):
    """The check above can fail: a planted top-level import breaks the
    collection, and a test that takes the fixture is deselected."""
    tests = pathlib.Path(__file__).resolve().parent
    for helper in tests.glob("*.py"):             # conftest and what it imports
        if not helper.name.startswith("test_"):
            (tmp_path / helper.name).write_text(helper.read_text())
    (tmp_path / "test_fixture.py").write_text(
        "def test_uses_the_oracle(slycot):\n    pass\n\n"
        "def test_plain():\n    pass\n")
    (tmp_path / "test_top_level.py").write_text("import slycot\n\n\ndef test_x():\n    pass\n")
    rc, out = _collect_without_slycot(tmp_path, "--continue-on-collection-errors")
    assert rc != 0 and "ERROR test_top_level.py" in out, out
    assert "test_plain" in out and "test_uses_the_oracle" not in out, out
    assert "(1 deselected), 1 error" in out, out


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


def test_the_slycot_marker_sees_every_way_of_calling_the_oracle():
    """conftest marks a test ``slycot`` from its source: a slycot routine
    through the module, or bare (a helper or module passed in), a
    python-control method that runs SLICOT, the tests' SLICOT helpers."""
    from conftest import _ORACLE
    for src in ("slycot.ab13dd(", "ref = ab13dd(G)", "s.sb10ad(", "sb10ad(n, m, np, ncon)",
                "method='slycot'", "control.linfnorm(G)", "control.hinfsyn(P, 1, 1)",
                "_slicot_reference(G)"):
        assert _ORACLE.search(src), src
    for src in ("hinfnorm(G)", "grid_max(G)  # a dense grid", "ab13dd_like = 1"):
        assert not _ORACLE.search(src), src
