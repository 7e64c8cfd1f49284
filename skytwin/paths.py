"""Where things are: the source checkout (if any), the shipped data, the default outputs.

The only module that derives paths from ``__file__``. A source checkout (the folder
above the package holds ``pyproject.toml``, as in a clone or an editable install) keeps
its data at its root: ``models/``, ``results/train/`` (training logs), ``results/``
(default outputs). An installed wheel (``pip install .``) carries the shipped policies
and training logs as data files under ``<prefix>/share/skytwin/``, and writes its
outputs under ``./results`` of the current folder. Result files record the paths they
name relative to the checkout (:func:`portable`), so they read the same in every clone.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
SUITES_DIR = PACKAGE_DIR / "suites"
"""The shipped scenario suites (``skytwin/suites/*.toml``, package data)."""
SHARE_DIR = Path(sys.prefix) / "share" / "skytwin"
"""Where a wheel install puts the shipped data (``[tool.setuptools.data-files]``)."""


def source_root() -> Path | None:
    """The source checkout holding the package, or None for an installed package."""
    root = PACKAGE_DIR.parent
    return root if (root / "pyproject.toml").is_file() else None


def shipped(relative: str, env_var: str | None = None) -> Path:
    """A shipped data folder: the first that exists of these, else ``./relative``.

    ``$env_var`` (when given and set), the checkout's ``relative``, the install's
    ``share/skytwin/relative``.
    """
    root = source_root()
    candidates = [p for p in (root / relative if root else None, SHARE_DIR / relative) if p]
    if env_var and os.environ.get(env_var):
        candidates.insert(0, Path(os.environ[env_var]))
    return next((p for p in candidates if p.is_dir()), Path(relative))


def models_dir() -> Path:
    """Where the shipped policies are: the first folder that exists of these.

    ``$SKYTWIN_MODELS``; ``models/`` of the source tree (a checkout or an editable
    install); ``<prefix>/share/skytwin/models`` (a wheel install, ``pip install .``);
    else ./models (:func:`shipped`).
    """
    return shipped("models", "SKYTWIN_MODELS")


def results_dir() -> Path:
    """Default output root: the checkout's ``results/``, else ``./results``."""
    root = source_root()
    return root / "results" if root else Path("results")


def portable(path: str | Path) -> str:
    """``path`` as a result file records it: relative to the checkout when inside it.

    An absolute path names the machine that wrote it (``/home/me/skytwin/models/x.pt``);
    relative to the repository root (``models/x.pt``) it names the same file in every
    clone. A path outside the checkout, or any path of an installed package, is kept as
    given. A reader of a recorded path takes an absolute one as it is and a relative one
    from the repository root.
    """
    root = source_root()
    if root is not None:
        try:
            return Path(path).resolve().relative_to(root).as_posix()
        except ValueError:
            pass
    return str(path)
