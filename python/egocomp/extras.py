"""The optional libraries: which extra installs each, and the one-line message when one is missing.

``import egocomp`` needs NumPy and PyWavelets only. The commands and modules that need more (the
lab's OpenCV and SciPy, the readers' PyAV and rosbags, the plots' matplotlib) check for them with
:func:`require` or import them with :func:`load`, so that a missing one is one line naming the
extra to install.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

__all__ = ["EXTRAS", "LIBRARIES", "NEEDS", "MissingExtra", "load", "require"]

# What the extras install: the import name, the name a user knows it by, and the extra.
LIBRARIES = {
    "cv2": "OpenCV",
    "scipy": "SciPy",
    "matplotlib": "matplotlib",
    "open3d": "Open3D",
    "av": "PyAV",
    "rosbags": "rosbags",
    "tqdm": "tqdm",
    "distributed": "Dask's distributed scheduler",
    "pyarrow": "pyarrow",
    "sklearn": "scikit-learn",
}
EXTRAS = {
    "cv2": "eval",
    "scipy": "eval",
    "matplotlib": "eval",
    "open3d": "peers",
    "av": "io",
    "rosbags": "io",
    "tqdm": "io",
    "distributed": "batch",
    "pyarrow": "batch",
    "sklearn": "recognition",
}
# What each command imports: the evaluation plots (matplotlib); both run the baselines (OpenCV,
# SciPy's KD-tree for ICP), and both make their sequences with OpenCV. stabilize reads and writes
# images with OpenCV and videos with PyAV, and shows its progress with tqdm (rosbags only for bags).
NEEDS = {
    "evaluate": ("cv2", "scipy", "matplotlib"),
    "bench": ("cv2", "scipy"),
    "stabilize": ("cv2", "av", "tqdm"),
    "batch": ("cv2", "av", "tqdm", "distributed", "pyarrow"),
    "recognize": ("cv2", "sklearn", "matplotlib"),
}
# A command whose extra installs all it needs, OpenCV included.
COMMAND_EXTRAS = {"stabilize": "io", "batch": "batch", "recognize": "recognition"}


class MissingExtra(ImportError):
    """A command's or module's libraries are not installed; the message names the extra that
    installs them."""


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
            raise MissingExtra(_message(f"egocomp {command}", needs, COMMAND_EXTRAS.get(command))) from None


def _message(who: str, modules: tuple[str, ...], extra: str | None = None) -> str:
    extras = extra or ",".join(dict.fromkeys(EXTRAS[m] for m in modules))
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
