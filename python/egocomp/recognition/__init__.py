"""Object recognition after compensation (the paper's section 3.4): HMAX features
(:mod:`~egocomp.recognition.hmax`), a detector on them that classifies and localises
(:mod:`~egocomp.recognition.detector`), its training sets (:mod:`~egocomp.recognition.training`)
and the experiment that measures what compensation does for it (:mod:`~egocomp.recognition.demo`).

It needs the ``recognition`` extra (``pip install 'egocomp[recognition]'``): OpenCV for the
filtering, scikit-learn for the SVM, matplotlib for the figure.
"""

from . import demo, training
from .detector import Box, Detector
from .hmax import HMAX, SERRE_BANDS, Band, gabor

__all__ = ["HMAX", "SERRE_BANDS", "Band", "Box", "Detector", "demo", "gabor", "training"]
