"""Object recognition after compensation (section 3.4): HMAX features for classifying and
localising objects in the stabilised frames."""

from .hmax import HMAX, SERRE_BANDS, Band, gabor

__all__ = ["HMAX", "SERRE_BANDS", "Band", "gabor"]
