"""The package as a user installs it: a wheel, outside the checkout.

A grader or a student installs fourdof_edu with pip (``pip install .`` or
from a wheel), not as an editable checkout. These tests build a wheel from
a copy of the checkout, install it into a fresh virtual environment in a
temporary folder, and run the library and the command line from another
folder, so nothing can come from the checkout: the designs and the pendulum
parameters must come from the wheel's package data.

To stay fast, the fresh environment does not download the dependencies
again: a ``.pth`` file puts the site-packages folders where this
interpreter found numpy, scipy, control and matplotlib *after* the
environment's own site-packages. Folders added by a ``.pth`` file do not
run the ``.pth`` files they contain, so the checkout's editable finder is
never installed there, and the test asserts that ``fourdof_edu`` is
imported from the fresh environment. (That the declared dependencies
install from the registry is checked by the minimum-versions step of
``.ci/run``, which installs them into a venv of their own.)

Separately, ``import fourdof_edu`` must not need the course's packages
(ipywidgets, IPython, jupyterlab): a grader's environment has only the
library's dependencies.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import venv
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEPENDENCIES = ("numpy", "scipy", "control", "matplotlib")


def _clean_env(**extra) -> dict:
    """The environment of a user's shell: no PYTHONPATH, no user site."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYTHON", "VIRTUAL_ENV", "PYTEST"))}
    env.update(PYTHONNOUSERSITE="1", OPENBLAS_NUM_THREADS="1",
               MPLBACKEND="Agg")
    env.update(extra)
    return env


def _run(args, cwd, env, timeout=600):
    out = subprocess.run(args, cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=timeout)
    assert out.returncode == 0, (
        f"{' '.join(map(str, args))} exited with {out.returncode}\n"
        f"--- stdout\n{out.stdout[-4000:]}\n--- stderr\n{out.stderr[-4000:]}")
    return out.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> pathlib.Path:
    """A wheel built from a copy of the checkout's files.

    A copy, so that a stale ``build/`` folder of the checkout cannot put
    files into the wheel that the checkout no longer has, and the build
    writes nothing into the checkout. Symbolic links are copied as links:
    ``fourdof_edu/data -> ../data`` must work in the copy as in a clone.
    """
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "dist", "*.egg-info", "__pycache__",
        ".ipynb_checkpoints", ".hypothesis", "reproduce-out", "out"))
    dist = base / "dist"
    # --no-build-isolation: the build uses this environment's setuptools
    # and wheel (both in the test extra) instead of downloading them.
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps",
          "--no-build-isolation", "-q", "-w", str(dist), str(src)],
         cwd=base, env=_clean_env())
    (whl,) = dist.glob("fourdof_edu-*.whl")
    return whl


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """A fresh venv in a temporary folder with the wheel installed in it.

    Returns ``(python, scripts folder, working folder)``; the working folder
    is outside both the checkout and the venv.
    """
    base = tmp_path_factory.mktemp("venv")
    env_dir = base / "env"
    venv.EnvBuilder(with_pip=False, symlinks=True).create(env_dir)
    scheme = {"base": str(env_dir), "platbase": str(env_dir)}
    purelib = pathlib.Path(sysconfig.get_path("purelib", vars=scheme))
    scripts = pathlib.Path(sysconfig.get_path("scripts", vars=scheme))
    python = scripts / pathlib.Path(sys.executable).name
    # where this interpreter has the dependencies (not the checkout)
    import importlib
    dirs = []
    for name in DEPENDENCIES:
        d = str(pathlib.Path(importlib.import_module(name).__file__).parents[1])
        if d not in dirs:
            dirs.append(d)
    assert str(ROOT) not in dirs, dirs
    (purelib / "_fourdof_test_deps.pth").write_text("\n".join(dirs) + "\n")
    # this pip installs into the fresh venv (--python); --ignore-installed:
    # the fourdof_edu of the dependency folders (the editable checkout) is
    # not this venv's, so pip must neither count it as installed nor remove it
    _run([sys.executable, "-m", "pip", "--python", str(python), "install",
          "--no-deps", "--no-index", "--ignore-installed", "-q", str(wheel)],
         cwd=base, env=_clean_env())
    work = base / "elsewhere"
    work.mkdir()
    return python, scripts, work


def test_wheel_holds_the_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    designs = sorted(p.name for p in (ROOT / "data" / "designs").glob("*.json"))
    assert designs, "data/designs holds no design files"
    for name in designs:
        assert f"fourdof_edu/data/designs/{name}" in names, name
    assert "fourdof_edu/data/pendulum.json" in names
    # every module of the checkout, and no test or notebook
    for py in (ROOT / "fourdof_edu").glob("*.py"):
        assert f"fourdof_edu/{py.name}" in names, py.name
    assert not any(n.startswith(("tests/", "course/", "benchmarks/")) for n in names)
    entry = [n for n in names if n.endswith("entry_points.txt")]
    text = zipfile.ZipFile(wheel).read(entry[0]).decode()
    assert "fourdof-edu = fourdof_edu.__main__:main" in text


def test_the_installed_library_is_the_wheels(installed):
    python, _scripts, work = installed
    code = textwrap.dedent("""
        import json, pathlib, sys
        import fourdof_edu as fd
        from fourdof_edu import designs
        names = designs.names()
        orders = {}
        for n in names:
            d = designs.build(n)
            orders[n] = int(d.P.nstates)
        p = fd.pendulum_linear()
        print(json.dumps({"file": fd.__file__, "design_dir": str(designs.DESIGN_DIR),
                          "names": names, "orders": orders,
                          "pendulum_states": int(p.nstates),
                          "version": fd.__version__}))
    """)
    info = json.loads(_run([str(python), "-c", code], cwd=work,
                           env=_clean_env()).strip().splitlines()[-1])
    env_dir = python.parents[1]
    for key in ("file", "design_dir"):
        path = pathlib.Path(info[key]).resolve()
        assert env_dir.resolve() in path.parents, (key, path)
        assert ROOT not in path.parents, (key, path)
    # the same designs as the checkout's data/, each built
    expected = sorted(p.stem for p in (ROOT / "data" / "designs").glob("*.json"))
    assert sorted(info["names"]) == expected
    assert all(n > 0 for n in info["orders"].values()), info["orders"]
    assert info["pendulum_states"] == 4


def test_console_script_lists_and_reproduces(installed):
    python, scripts, work = installed
    exe = scripts / "fourdof-edu"
    assert exe.exists(), "pip did not install the fourdof-edu console script"
    env = _clean_env()
    listed = _run([str(exe), "list"], cwd=work, env=env).split()
    expected = sorted(p.stem for p in (ROOT / "data" / "designs").glob("*.json"))
    assert sorted(listed) == expected
    version = _run([str(exe), "--version"], cwd=work, env=env)
    import fourdof_edu
    assert fourdof_edu.__version__ in version, version
    _run([str(exe), "reproduce", "article-incomplete", "--out", "out"],
         cwd=work, env=env)
    folder = work / "out" / "article-incomplete"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["name"] == "article-incomplete"
    for name in ("weights.png", "mu.png", "simulation.png", "simulation.csv"):
        assert (folder / name).stat().st_size > 0, name


def test_help_reads_no_design_file(installed, tmp_path):
    """``--help`` works even where the design files cannot be read.

    The installed venv is shared by the tests of this module, so its data is
    hidden, not deleted: ``designs.DESIGN_DIR`` points at an empty folder
    before the command line is built.
    """
    python, _scripts, work = installed
    empty = tmp_path / "no-designs"
    empty.mkdir()
    # both helps in one process (one import of the library, not two); each
    # ends in SystemExit, whose code must be 0
    code = ("import pathlib\n"
            "import fourdof_edu.designs as d\n"
            f"d.DESIGN_DIR = pathlib.Path({str(empty)!r})\n"
            "from fourdof_edu.__main__ import main\n"
            "for args in (['--help'], ['reproduce', '--help']):\n"
            "    try:\n"
            "        main(args)\n"
            "    except SystemExit as e:\n"
            "        assert not e.code, (args, e.code)\n"
            "    print('=== end of', ' '.join(args), flush=True)\n")
    out = _run([str(python), "-c", code], cwd=work, env=_clean_env())
    parts = out.split("=== end of")
    assert len(parts) == 3, out
    for part in parts[:2]:
        assert "usage" in part.lower(), out
    assert "reproduce" in parts[1].split("usage")[-1], out     # the subcommand's own help


BLOCKER = textwrap.dedent("""
    import sys
    BLOCKED = ("ipywidgets", "IPython", "jupyterlab", "notebook", "ipykernel")

    class Blocker:
        # a grader's environment: the course's packages are not installed
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked in this test")
            return None

    sys.meta_path.insert(0, Blocker())
""")


def test_library_imports_and_designs_without_the_course_packages():
    code = BLOCKER + textwrap.dedent("""
        import fourdof_edu as fd
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
        assert not loaded, loaded
        d = fd.designs.build("pendulum-input")
        res = d.synthesize("hinf")
        ex = fd.explore("pendulum-input", figure=False)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
        assert not loaded, loaded
        try:
            fd.weight_explorer("pendulum-input")
        except ImportError as err:
            assert "ipywidgets" in str(err) and "course" in str(err), err
        else:
            raise AssertionError("weight_explorer worked without ipywidgets")
        print("ok", res.gamma, ex.numbers["controller_order"])
    """)
    out = _run([sys.executable, "-c", code], cwd=ROOT, env=_clean_env())
    assert out.startswith("ok"), out


def test_importing_the_library_loads_no_course_package():
    """Where ipywidgets is installed too, ``import fourdof_edu`` leaves it alone."""
    code = textwrap.dedent("""
        import sys
        import fourdof_edu, fourdof_edu.widgets, fourdof_edu.tradeoff
        course = ("ipywidgets", "IPython", "jupyterlab", "ipykernel")
        print(sorted(m for m in sys.modules if m.split(".")[0] in course))
        # and the widget is still there when asked for (in the same process:
        # what the import left alone loads on demand)
        import ipywidgets
        w = fourdof_edu.widgets
        assert issubclass(w.WeightExplorer, ipywidgets.VBox)
        print(w.WeightExplorer.__module__, w.WeightExplorer.__qualname__)
    """)
    out = _run([sys.executable, "-c", code], cwd=ROOT, env=_clean_env())
    first, second = out.strip().splitlines()
    assert first == "[]", out
    assert second.split() == ["fourdof_edu.widgets", "WeightExplorer"]


def test_the_blocker_blocks():
    """The check above can fail: with the blocker, ipywidgets cannot load."""
    code = BLOCKER + "import ipywidgets\n"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT,
                         env=_clean_env(), capture_output=True, text=True)
    assert out.returncode != 0 and "blocked" in out.stderr
