"""A detector on HMAX features: a linear SVM on the C2 features says whether an image holds the
object, and its weights over the S2 maps say where (the paper's section 3.4)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..extras import load
from .hmax import HMAX, MIN_SIDE

__all__ = ["Box", "Detector"]

FORMAT = 1  # the version of the saved detector's arrays


@dataclass(frozen=True)
class Box:
    """A detection: its top-left corner, its size (pixels) and its response."""

    x: float
    y: float
    w: float
    h: float
    score: float

    @property
    def centre(self) -> tuple[float, float]:
        """(x, y) of the box's centre."""
        return (self.x + self.w / 2.0, self.y + self.h / 2.0)

    def iou(self, other: Box) -> float:
        """Intersection over union with ``other``."""
        ix = max(0.0, min(self.x + self.w, other.x + other.w) - max(self.x, other.x))
        iy = max(0.0, min(self.y + self.h, other.y + other.h) - max(self.y, other.y))
        inter = ix * iy
        union = self.w * self.h + other.w * other.h - inter
        return inter / union if union > 0 else 0.0


class Detector:
    """An object detector: HMAX's C2 features, standardised, under a linear SVM.

    Make one with :meth:`train` or :meth:`load`. :meth:`score` gives the SVM's decision value of
    whole images (above 0: the object); :meth:`localize` finds the object in a larger image from
    the S2 maps, weighted as the SVM weighs their C2 maxima.

    Attributes
    ----------
    hmax : HMAX
        The features.
    weights : ndarray of shape (n,)
        The SVM's weights over the standardised features.
    bias : float
    mean, scale : ndarray of shape (n,)
        The features' standardisation.
    size : (int, int)
        (w, h) of the object as trained: the boxes :meth:`localize` draws.
    """

    def __init__(
        self,
        hmax: HMAX,
        weights: np.ndarray,
        bias: float,
        mean: np.ndarray,
        scale: np.ndarray,
        size: tuple[int, int],
    ) -> None:
        self.hmax = hmax
        self.weights = np.asarray(weights, np.float64)
        self.bias = float(bias)
        self.mean = np.asarray(mean, np.float64)
        self.scale = np.asarray(scale, np.float64)
        self.size = (int(size[0]), int(size[1]))

    @classmethod
    def train(
        cls,
        positives: Sequence[np.ndarray],
        negatives: Sequence[np.ndarray],
        hmax: HMAX | None = None,
        *,
        prototypes: int = 200,
        c: float = 1.0,
        seed: int = 0,
    ) -> Detector:
        """Fit a detector.

        Parameters
        ----------
        positives, negatives : sequence of ndarray of shape (H, W) or (H, W, 3), uint8
            Images of the object (crops of it, all of about one size) and of anything else, each
            at least 16 × 16 pixels (:data:`~egocomp.recognition.hmax.MIN_SIDE`).
        hmax : HMAX, optional
            Features with their prototypes; else a new ``HMAX`` whose ``prototypes`` are sampled
            from the positives, of Serre et al.'s widths (4, 8, 12 and 16 C1 units) where the
            smallest image fits them (68 × 68 pixels), else of those widths scaled to its C1 grid
            (:meth:`HMAX.scaled_sizes`): 1, 2 and 3 units for 16 × 16 crops, 2 to 5 for the
            27 × 30 of an object at 176 × 144.
        c : float
            The SVM's regularisation (scikit-learn's ``LinearSVC(C=c)``).
        seed : int
            Seeds the prototypes' sampling and the SVM.

        Raises
        ------
        ValueError
            No positive or no negative image, or an image under 16 pixels a side.
        """
        if not len(positives) or not len(negatives):
            raise ValueError(f"train needs positives and negatives, got {len(positives)} and {len(negatives)}")
        load("sklearn", "egocomp.recognition")
        from sklearn import svm

        if hmax is None:
            # The prototypes' widths scaled, where need be, to the smallest image's C1 grid.
            for kind, group in (("positives", positives), ("negatives", negatives)):
                for k, image in enumerate(group):
                    if min(np.shape(image)[:2]) < MIN_SIDE:
                        raise ValueError(
                            f"{kind}[{k}] must be at least {MIN_SIDE} × {MIN_SIDE} pixels, got shape {np.shape(image)}"
                        )
            images = [*positives, *negatives]
            smallest = (min(i.shape[0] for i in images), min(i.shape[1] for i in images))
            hmax = HMAX()
            sizes = hmax.scaled_sizes(smallest)
            hmax.fit_prototypes(list(positives), n=prototypes, sizes=sizes, seed=seed)
        x = np.array([hmax.features(i) for i in [*positives, *negatives]])
        y = np.array([1] * len(positives) + [0] * len(negatives))
        mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-9
        model = svm.LinearSVC(C=c, dual="auto", random_state=seed, max_iter=20000).fit((x - mean) / scale, y)
        h = int(np.median([p.shape[0] for p in positives]))
        w = int(np.median([p.shape[1] for p in positives]))
        return cls(hmax, model.coef_[0], float(model.intercept_[0]), mean, scale, (w, h))

    def score(self, images: Sequence[np.ndarray]) -> np.ndarray:
        """The SVM's decision value of each image (above 0: the object)."""
        x = np.array([self.hmax.features(i) for i in images]).reshape(len(images), -1)
        return ((x - self.mean) / self.scale) @ self.weights + self.bias

    def response(self, image: np.ndarray) -> np.ndarray:
        """The (H, W) map of the SVM's decision value for a window of the trained size centred at
        each pixel: each prototype's C2 over the window is the maximum of its S2 map over the units
        whose receptive fields lie inside the window, so this is :meth:`score` of every crop at
        once. -inf where the window leaves the image."""
        cv2 = load("cv2", "egocomp.recognition")
        maps = self.hmax.s2_maps(image)
        w, h = self.size
        per_unit = self.weights / self.scale  # the SVM's weights over the unstandardised C2
        r = np.full(maps.shape[1:], self.bias - float(per_unit @ self.mean))
        for weight, s2, extent in zip(per_unit, maps, self.hmax.prototype_extent):
            inner = (max(1, w - int(extent)), max(1, h - int(extent)))
            r += weight * cv2.dilate(s2, cv2.getStructuringElement(cv2.MORPH_RECT, inner))
        ih, iw = image.shape[:2]  # the maps are on the image grid
        inside = np.zeros(r.shape, bool)
        inside[h // 2 : ih - (h - h // 2) + 1, w // 2 : iw - (w - w // 2) + 1] = True
        return np.where(inside, r, -np.inf)

    def localize(self, image: np.ndarray, k: int = 3) -> list[Box]:
        """The ``k`` strongest detections in ``image``: the response's highest peaks at least half a
        box apart, each a box of the trained size centred on its peak, strongest first."""
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        r = self.response(image).astype(np.float64)
        w, h = self.size
        out: list[Box] = []
        taken = np.zeros(r.shape, bool)
        order = np.argsort(r, axis=None)[::-1]
        for flat in order:
            if len(out) == k:
                break
            y, x = divmod(int(flat), r.shape[1])
            if taken[y, x] or not np.isfinite(r[y, x]):
                continue
            out.append(Box(x - w / 2.0, y - h / 2.0, float(w), float(h), float(r[y, x])))
            taken[max(0, y - h // 2) : y + h // 2 + 1, max(0, x - w // 2) : x + w // 2 + 1] = True
        return out

    def save(self, path: str | os.PathLike[str]) -> None:
        """Save as an ``.npz`` of plain arrays (no pickle): :meth:`load` reads it."""
        arrays = {f"hmax_{k}": v for k, v in self.hmax.to_arrays().items()}
        arrays.update(
            format=np.array(FORMAT),
            weights=self.weights,
            bias=np.array(self.bias),
            mean=self.mean,
            scale=self.scale,
            size=np.array(self.size),
        )
        np.savez(path, **arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Detector:
        """A detector :meth:`save` wrote.

        Raises
        ------
        ValueError
            Not such a file (naming it and what is missing).
        """
        with np.load(Path(path), allow_pickle=False) as z:
            missing = {"format", "weights", "bias", "mean", "scale", "size"} - set(z.files)
            if missing:
                raise ValueError(f"{path} is not a saved egocomp Detector: it lacks {', '.join(sorted(missing))}")
            if int(z["format"]) != FORMAT:
                raise ValueError(f"{path} is a Detector of format {int(z['format'])}, this egocomp reads {FORMAT}")
            hmax = HMAX.from_arrays({k[len("hmax_") :]: z[k] for k in z.files if k.startswith("hmax_")})
            size = tuple(int(v) for v in z["size"])
            return cls(hmax, z["weights"], float(z["bias"]), z["mean"], z["scale"], (size[0], size[1]))
