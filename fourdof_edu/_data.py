"""Where the package's data files are: ``fourdof_edu/data`` inside the package.

The source of the data is the top-level ``data/`` folder of the repository
(the design cards, ``pendulum.json``, with their reasons). The package ships
it as package data: in the repository ``fourdof_edu/data`` is a symbolic link
to ``../data``, which setuptools follows when it builds a wheel, so an
installed package (wheel, ``pip install .``) carries its own copy and an
editable install reads the repository's files through the link.

The files are found with :mod:`importlib.resources`, so the location is the
one the import system reports for the installed package, not a path guessed
from ``__file__``.
"""
from __future__ import annotations

import pathlib
from importlib import resources

__all__ = ["data_path"]


def _root() -> pathlib.Path:
    """The package's data folder as a file-system path.

    ``importlib.resources.files`` gives a real directory for an unpacked
    package (what pip installs). A checkout where the symbolic link was not
    created (a file system or a ``git`` without symlink support turns it into
    a small text file) falls back to the repository's ``data/`` beside the
    package, so a clone still works.
    """
    here = resources.files("fourdof_edu") / "data"
    path = pathlib.Path(str(here))
    if path.is_dir():
        return path
    repo = pathlib.Path(__file__).resolve().parent.parent / "data"
    return repo if repo.is_dir() else path


def data_path(*parts: str) -> pathlib.Path:
    """The path of a data file or folder of the package.

    Parameters
    ----------
    *parts : str
        Path components below the data folder, e.g. ``'designs'`` or
        ``'pendulum.json'``.

    Returns
    -------
    pathlib.Path
        The path; it may not exist (the callers say what to do then).

    Examples
    --------
    >>> data_path('designs').is_dir()
    True
    >>> data_path('pendulum.json').name
    'pendulum.json'
    """
    return _root().joinpath(*parts)
