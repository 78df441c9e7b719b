"""The lab: the tools that measure egocomp against the paper, not part of the estimator's API.

:mod:`egocomp.lab.methods` names every method once (egocomp's configurations and ways of running,
the NumPy reference, the OpenCV baselines); :mod:`egocomp.lab.evaluation` scores them on
ground-truth sequences (the paper's Table 1, Figs. 5 and 8, ``egocomp evaluate``);
:mod:`egocomp.lab.benchmark` times them (Table 2, ``egocomp bench``); :mod:`egocomp.lab.baselines`
holds the baselines; :mod:`egocomp.lab.confidence` measures whether ``Motion.confidence`` ranks the
error.

The tools need OpenCV, SciPy and matplotlib, the ``eval`` extra (``pip install 'egocomp[eval]'``);
the estimator needs none of them, so ``import egocomp`` never imports them. This package's own
import and :mod:`egocomp.lab.methods` do not either: :func:`require` checks for them first, so that
a command can say what is missing in one line. The peers from other libraries (Open3D's RGB-D
odometry in :mod:`egocomp.lab.real`) are the ``peers`` extra, imported by :func:`load` when such a
method first runs.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

__all__ = ["EXTRA", "EXTRAS", "LIBRARIES", "NEEDS", "MissingExtra", "load", "require"]

EXTRA = "eval"
# What the extras install: the import name, the name a user knows it by, and the extra.
LIBRARIES = {"cv2": "OpenCV", "scipy": "SciPy", "matplotlib": "matplotlib", "open3d": "Open3D"}
EXTRAS = {"cv2": EXTRA, "scipy": EXTRA, "matplotlib": EXTRA, "open3d": "peers"}
# What each command imports: the evaluation plots (matplotlib); both run the baselines (OpenCV,
# SciPy's KD-tree for ICP), and both make their sequences with OpenCV.
NEEDS = {"evaluate": ("cv2", "scipy", "matplotlib"), "bench": ("cv2", "scipy")}


class MissingExtra(ImportError):
    """A lab command's libraries are not installed; the message names the extra that installs them."""


def _and(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def require(command: str) -> None:
    """Check that ``egocomp <command>`` can import the libraries it needs (:data:`NEEDS`).

    Raises
    ------
    MissingExtra
        One of them cannot be imported; the message is one line, e.g.
        ``egocomp evaluate needs OpenCV, SciPy and matplotlib: pip install 'egocomp[eval]'``.
    """
    needs = NEEDS[command]
    for module in needs:
        try:
            importlib.import_module(module)
        except ImportError:
            raise MissingExtra(_message(f"egocomp {command}", needs)) from None


def _message(who: str, modules: tuple[str, ...]) -> str:
    extras = ",".join(dict.fromkeys(EXTRAS[m] for m in modules))
    return f"{who} needs {_and([LIBRARIES[m] for m in modules])}: pip install 'egocomp[{extras}]'"


def load(module: str, who: str) -> ModuleType:
    """Import one of :data:`LIBRARIES` for ``who`` (a method's name, say).

    Raises
    ------
    MissingExtra
        It cannot be imported: one line naming the extra, e.g. ``open3d-rgbd needs Open3D: pip
        install 'egocomp[peers]'``, and, if it is installed but does not load (a system library it
        links is missing), why not.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        message = _message(who, (module,))
        if importlib.util.find_spec(module) is not None:
            message += f" (it is installed, but importing it failed: {exc})"
        raise MissingExtra(message) from exc
