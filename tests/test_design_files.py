"""Bad design files: every one is refused when it is read, in one message
that names the file and the key, and never after a synthesis.

Each test works on a copy of data/designs in tmp_path (``designs.DESIGN_DIR``
is monkeypatched), so the repository's files are never touched.
"""
import json
import re
import shutil

import pytest

from fourdof_edu import designs
from fourdof_edu.__main__ import main
from fourdof_edu.designs import Design, DesignFileError

NAME = "article-incomplete"


@pytest.fixture
def folder(tmp_path, monkeypatch):
    d = tmp_path / "designs"
    shutil.copytree(designs.DESIGN_DIR, d)
    monkeypatch.setattr(designs, "DESIGN_DIR", d)
    return d


@pytest.fixture
def no_synthesis(monkeypatch):
    """Any synthesis fails the test: the checks must come before it."""
    def refuse(self, *args, **kwargs):
        raise AssertionError("a synthesis ran before the checks")
    monkeypatch.setattr(Design, "synthesize", refuse)


def edit(folder, name, path, value=None, delete=False):
    """Set (or delete) one entry of a design file, addressed by a key path."""
    f = folder / f"{name}.json"
    spec = json.loads(f.read_text())
    *parents, last = path
    node = spec
    for p in parents:
        node = node[p]
    if delete:
        del node[last]
    else:
        node[last] = value
    f.write_text(json.dumps(spec))
    return f


def dotted(path):
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


REQUIRED = [("name",), ("title",), ("thesis",), ("plant",), ("sizes",),
            ("sizes", "n_r"), ("sizes", "n_a"), ("weights",), ("systems",),
            ("inputvar",), ("outputvar",), ("input_to",), ("nmeas",), ("ncon",),
            ("blk",), ("omega",), ("omega", "num"), ("dk",), ("dk", "iterations"),
            ("dk", "order"), ("alarm_filter",), ("scenario",), ("scenario", "t_end"),
            ("scenario", "dt"), ("scenario", "reference"), ("scenario", "faults"),
            ("scenario", "faults", 0, "location"), ("threshold_fraction",),
            ("thesis_values",), ("alarm_tracks",)]


@pytest.mark.parametrize("path", REQUIRED, ids=dotted)
def test_a_missing_key_is_named_with_its_file(folder, path):
    f = edit(folder, NAME, path, delete=True)
    key = dotted(path)
    for call in (designs.load_spec, designs.build):
        with pytest.raises(DesignFileError) as err:
            call(NAME)
        assert err.value.key == key and err.value.path == str(f)
        assert str(err.value).startswith(f"Design file {f}: key {key!r} is missing")
    # names() reads every file: it says which one is bad
    with pytest.raises(DesignFileError, match=re.escape(f"{NAME}.json: key '{key}'")):
        designs.names()


BAD_VALUES = [
    (("sizes", "n_a"), 0, "positive integer"),
    (("sizes", "n_a"), "2", "positive integer"),
    (("nmeas",), 5, "4 .n_r . n_y"),
    (("blk",), [[1]], "rows, cols"),
    (("omega", "num"), 1, "at least 2"),
    (("omega", "stop"), -7, "larger than omega.start"),
    (("dk", "iterations"), 0, "positive integer"),
    (("scenario", "dt"), -0.1, "0 < dt <= t_end"),
    (("scenario", "faults", 0, "channel"), 2, "channel below 2"),
    (("scenario", "faults", 0, "location"), "valve", "'actuator' or 'sensor'"),
    (("scenario", "reference"), [None], "n_r = 2 entries"),
    (("scenario", "reference", 1), {"jump": {"time": 10}}, "step"),
    (("scenario", "reference", 1, "step"), {"when": 10}, "missing"),
    (("alarm_tracks",), [["actuator", 0]], "n_a = 2 entries"),
    (("weights", "Wc", "type"), "pid", "'nd', 'zp' or 'const'"),
    (("weights", "Wd", "zeros"), [[1, 2, 3]], r"\[real, imaginary\] pairs"),
    (("threshold_fraction",), 2, r"\(0, 1\]"),
    (("alarm_filter",), "Wq", "name of a one-weight entry"),
    (("systems",), ["G", "Wu", "Wc", "Wd", "Wq"], "a weight name"),
    (("name",), "article-other", "file name without .json"),
]


@pytest.mark.parametrize("path, value, message", BAD_VALUES,
                         ids=[f"{dotted(p)}={v!r}" for p, v, _ in BAD_VALUES])
def test_a_mistyped_key_is_named_with_what_was_expected(folder, path, value, message):
    f = edit(folder, NAME, path, value)
    with pytest.raises(DesignFileError, match=message) as err:
        designs.load_spec(NAME)
    assert str(f) in str(err.value)
    # the key named is the one edited or the entry that holds it
    assert dotted(path).startswith(err.value.key) or err.value.key.startswith(dotted(path))


def test_a_file_that_is_not_json_is_named(folder):
    (folder / f"{NAME}.json").write_text('{"name": "article-incomplete",')
    with pytest.raises(DesignFileError, match=f"{NAME}.json: is not valid JSON"):
        designs.load_spec(NAME)


def test_an_interconnection_or_blk_that_does_not_fit_fails_in_build(folder):
    """Errors the file's values alone cannot show come from build, still
    before any synthesis, and still name the file and the keys."""
    edit(folder, NAME, ("input_to", "Wc"), "[G + q - r]")
    with pytest.raises(DesignFileError, match=r"key 'inputvar, outputvar, input_to' "
                       r"the interconnection does not build: .*'q'"):
        designs.build(NAME)
    edit(folder, NAME, ("input_to", "Wc"), "[G + n - r]")
    designs.build(NAME)
    edit(folder, NAME, ("blk",), [[1, 1], [1, 1], [5, 6]])
    with pytest.raises(DesignFileError, match=r"key 'blk' covers 7 inputs w and 8 "
                       r"outputs z, but the interconnection has 8 and 8"):
        designs.build(NAME)


def test_optional_keys_take_their_stated_defaults(folder):
    edit(folder, "pendulum-input", ("scenario", "input_gain"), delete=True)
    d = designs.build("pendulum-input")
    assert d.scenario().input_gain == 1.0
    edit(folder, "pendulum-input", ("output_labels",), delete=True)
    assert "output_labels" not in designs.build("pendulum-input").spec


def test_one_bad_file_does_not_break_the_others(folder, capsys, tmp_path, no_synthesis):
    f = edit(folder, "pendulum-nd", ("thesis",), delete=True)
    files = sorted(folder.glob("*.json"))
    good, bad = designs.scan()
    assert "pendulum-nd" not in good and len(good) == len(files) - 1
    assert [e.path for e in bad] == [str(f)] and bad[0].key == "thesis"
    # list prints every good design and one line naming the bad file
    assert main(["list"]) == 2
    out, err = capsys.readouterr()
    assert out.split() == good
    assert err.count("\n") == 1 and f"{f}: key 'thesis' is missing" in err
    # a good design still builds; the bad one is refused before any work
    assert designs.build(NAME).name == NAME
    assert main(["reproduce", "pendulum-nd", "--out", str(tmp_path / "o")]) == 2
    assert "key 'thesis' is missing" in capsys.readouterr().err
    assert main(["reproduce", "--all", "--out", str(tmp_path / "o")]) == 2
    assert "pendulum-nd.json" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    # the help never reads the files
    assert main(["reproduce", "--help"]) == 0


def test_a_bad_file_stops_the_cli_before_any_synthesis(folder, capsys, tmp_path,
                                                       no_synthesis):
    edit(folder, NAME, ("scenario",), delete=True)
    assert main(["reproduce", NAME, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"{NAME}.json: key 'scenario' is missing" in err


def test_a_file_named_like_a_path_is_reported(folder):
    shutil.copy(folder / f"{NAME}.json", folder / "my design.json")
    files = sorted(folder.glob("*.json"))
    good, bad = designs.scan()
    assert len(good) == len(files) - 1 and len(bad) == 1 and "my design.json" in str(bad[0])
