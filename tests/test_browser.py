"""A real-browser check of the course: JupyterLab in headless Chromium.

nbval runs the notebooks' code, but not what a student sees: whether the
widget front end loads, renders the weight explorer's sliders, and redraws
the figure when a slider moves. This test starts JupyterLab on a copy of ``course/``,
opens ``10_choosing_weights.ipynb`` in Chromium (Debian's ``chromium``
package, driven by Playwright), runs all cells, checks that the widgets
rendered without "Error displaying widget", moves the first slider and
checks that the explorer's figure changed. The copy of the chapter ends
with the last cell that builds a widget (:func:`through_the_last_widget`):
the cells after it compute (a tradeoff map, exercises) and show no widget,
and nbval runs them. It saves screenshots before and
after into the pytest temporary folder (the path is printed).

Needs ``/usr/bin/chromium`` (``apt-get install chromium``; ``.ci/run``
installs it). Without it the test fails with that instruction.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

COURSE = Path(__file__).resolve().parent.parent / "course"
NOTEBOOK = "10_choosing_weights.ipynb"
TOKEN = "fourdof-browser-test"


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    raise RuntimeError(
        "The browser check needs Chromium: install Debian's package with "
        "'apt-get install chromium' (.ci/run does this), then run pytest again.")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_lab(root: Path, port: int, log: Path):
    env = dict(os.environ, JUPYTER_PLATFORM_DIRS="1")
    cmd = [sys.executable, "-m", "jupyter", "lab", "--no-browser",
           f"--port={port}", "--ip=127.0.0.1", f"--ServerApp.root_dir={root}",
           f"--IdentityProvider.token={TOKEN}", "--ServerApp.allow_root=True"]
    proc = subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT,
                            env=env, cwd=root)
    url = f"http://127.0.0.1:{port}/api/status?token={TOKEN}"
    deadline = time.time() + 90
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"JupyterLab exited: {log.read_text()[-2000:]}")
        try:
            urllib.request.urlopen(url, timeout=2)
            return proc
        except OSError:
            time.sleep(0.5)
    proc.kill()
    raise RuntimeError(f"JupyterLab did not start in 90 s: {log.read_text()[-2000:]}")


def run_notebook_in_browser(root: Path, notebook: str, shots: Path, *,
                            timeout_s: float = 240.0) -> dict:
    """Open ``notebook`` in JupyterLab in headless Chromium, run all cells,
    move the first slider; return what was seen."""
    from playwright.sync_api import sync_playwright
    port = _free_port()
    lab = _start_lab(root, port, shots / "jupyterlab.log")
    seen = {}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=_chromium(), headless=True,
                                         args=["--no-sandbox", "--disable-gpu"])
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/lab/tree/{notebook}?token={TOKEN}",
                      timeout=120_000)
            try:
                _drive(page, seen, shots, timeout_s)
            except Exception:
                page.screenshot(path=str(shots / "failure.png"), full_page=True)
                raise
            browser.close()
    finally:
        lab.terminate()
        try:
            lab.wait(timeout=20)
        except subprocess.TimeoutExpired:
            lab.kill()
    return seen


def _accept_kernel_dialog(page):
    """JupyterLab may ask which kernel to start: take the proposed one."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    try:
        page.click(".jp-Dialog .jp-mod-accept", timeout=5_000)
    except PlaywrightTimeout:
        pass


def _drive(page, seen, shots, timeout_s):
    """Run all cells, check the widgets, move a slider, watch the figure."""
    page.wait_for_selector(".jp-Notebook", timeout=120_000)
    # wait for the kernel, then Run > Run All Cells
    page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']",
                           timeout=120_000)
    _accept_kernel_dialog(page)
    page.click(".lm-MenuBar-itemLabel:text-is('Run')", timeout=30_000)
    page.click(".lm-Menu-itemLabel:text-is('Run All Cells')", timeout=30_000)
    _accept_kernel_dialog(page)
    slider = page.wait_for_selector(".widget-slider .noUi-handle, .widget-slider input[type=range]",
                                    timeout=timeout_s * 1000)
    # the explorer draws its figure once when it is built
    page.wait_for_selector(".widget-output img, .jp-OutputArea-output img",
                           timeout=timeout_s * 1000)
    # wait until every cell has run
    page.wait_for_function(
        "() => [...document.querySelectorAll('.jp-InputArea-prompt')]"
        ".every(p => !p.textContent.includes('*'))",
        timeout=timeout_s * 1000)
    page.wait_for_timeout(1000)
    page.screenshot(path=str(shots / "before.png"), full_page=True)
    text = page.inner_text(".jp-Notebook")
    seen["errors"] = [s for s in ("Error displaying widget", "Traceback",
                                  "Model not found") if s in text]
    seen["n_sliders"] = page.locator(".widget-slider").count()
    img = page.locator(".widget-output img").first
    seen["before"] = img.get_attribute("src")
    # move the first slider: focus its handle and press the arrow keys
    slider.scroll_into_view_if_needed()
    slider.focus()
    for _ in range(5):
        page.keyboard.press("ArrowRight")
    page.keyboard.press("End")
    deadline = time.time() + timeout_s
    after = seen["before"]
    while time.time() < deadline:
        page.wait_for_timeout(500)
        after = page.locator(".widget-output img").first.get_attribute("src")
        if after != seen["before"]:
            break
    seen["after"] = after
    page.wait_for_timeout(500)
    page.screenshot(path=str(shots / "after.png"), full_page=True)


#: What a code cell that shows a widget contains.
WIDGET_CALLS = ("weight_explorer(", "ipywidgets", "progress=True", "interact(",
                "ProgressBar(")


def through_the_last_widget(path: Path) -> int:
    """Cut a notebook after its last code cell that builds a widget; return
    how many cells were cut."""
    nb = json.loads(path.read_text())
    cells = nb["cells"]
    shows = [i for i, c in enumerate(cells) if c["cell_type"] == "code"
             and any(w in "".join(c["source"]) for w in WIDGET_CALLS)]
    assert shows, f"{path.name} builds no widget: nothing for the browser to check"
    nb["cells"] = cells[:shows[-1] + 1]
    path.write_text(json.dumps(nb, indent=1))
    return len(cells) - len(nb["cells"])


def test_the_cut_keeps_every_widget(tmp_path):
    nb = {"cells": [{"cell_type": "code", "source": ["x = 1"]},
                    {"cell_type": "code", "source": ["ex = weight_explorer('a')"]},
                    {"cell_type": "markdown", "source": ["text"]},
                    {"cell_type": "code", "source": ["m = tradeoff_map(..., progress=True)"]},
                    {"cell_type": "code", "source": ["heavy()"]}],
          "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    path = tmp_path / "n.ipynb"
    path.write_text(json.dumps(nb))
    assert through_the_last_widget(path) == 1
    assert [c["source"] for c in json.loads(path.read_text())["cells"]][-1] == [
        "m = tradeoff_map(..., progress=True)"]


def test_weight_explorer_renders_and_redraws_in_a_real_browser(tmp_path):
    # a copy of the course: JupyterLab autosaves what it runs (outputs,
    # checkpoints), and the committed notebooks stay without outputs
    root = tmp_path / "course"
    shutil.copytree(COURSE, root, ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    assert through_the_last_widget(root / NOTEBOOK) > 0
    seen = run_notebook_in_browser(root, NOTEBOOK, tmp_path)
    print(f"screenshots: {tmp_path / 'before.png'}, {tmp_path / 'after.png'}")
    assert not seen["errors"], seen["errors"]
    assert seen["n_sliders"] >= 2
    assert seen["before"] and seen["before"].startswith("data:image/png")
    assert seen["after"] != seen["before"], "the figure did not change when the slider moved"
    assert (tmp_path / "before.png").stat().st_size > 10_000
    assert (tmp_path / "after.png").stat().st_size > 10_000
