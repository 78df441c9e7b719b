"""The lab: the tools that measure egocomp against the paper, not part of the estimator's API.

:mod:`egocomp.lab.methods` names every method once (egocomp's configurations and ways of running,
the NumPy reference, the OpenCV baselines); :mod:`egocomp.lab.evaluation` scores them on
ground-truth sequences (the paper's Table 1, Figs. 5 and 8, ``egocomp evaluate``);
:mod:`egocomp.lab.benchmark` times them (Table 2, ``egocomp bench``); :mod:`egocomp.lab.baselines`
holds the baselines; :mod:`egocomp.lab.confidence` measures whether ``Motion.confidence`` ranks the
error; :mod:`egocomp.lab.end_to_end` is the end-to-end accuracy protocol on the shared scenes
(``python -m egocomp.lab.end_to_end``). :func:`add_parsers` registers the lab's subcommands,
``egocomp evaluate`` and ``egocomp bench`` (:mod:`egocomp.lab.commands`), when the command line
builds its parser.

The tools need OpenCV, SciPy and matplotlib, the ``eval`` extra (``pip install 'egocomp[eval]'``);
the estimator needs none of them, so ``import egocomp`` never imports them. This package's own
import and :mod:`egocomp.lab.methods` do not either: :func:`require` checks for them first, so that
a command can say what is missing in one line (:mod:`egocomp.extras`). The peers from other libraries (Open3D's RGB-D
odometry in :mod:`egocomp.lab.real`) are the ``peers`` extra, imported by :func:`load` when such a
method first runs.
"""

from __future__ import annotations

from ..extras import EXTRAS, LIBRARIES, NEEDS, MissingExtra, load, require
from .commands import add_parsers

__all__ = ["EXTRAS", "LIBRARIES", "NEEDS", "MissingExtra", "add_parsers", "load", "require"]
