"""HMAX object features (section 3.4): the S1 → C1 → S2 → C2 hierarchy of Serre et al. (2007), which
the paper uses to recognise and localise objects in the compensated frames.

* **S1**: a bank of Gabor filters, four orientations by two scales a band, applied to the gray image;
  each unit is the normalised dot product ``|<F, X>| / ‖X‖`` of a zero-mean, unit-norm filter ``F``
  and the image patch ``X`` under it, so it lies in [0, 1] whatever the patch's contrast.
* **C1**: per band, the maximum over the band's two scales and over a ``grid × grid`` neighbourhood
  sampled every ``step`` pixels, for each orientation.
* **S2**: a Gaussian radial basis function of the distance from every C1 patch to each prototype
  patch sampled from the C1 of training images: ``exp(-‖X - P‖² / (2 σ² α))`` with ``α = (s / 4)²``
  for a prototype of ``s × s`` C1 units, so that prototypes of every size give comparable responses.
* **C2**: each prototype's maximum S2 response over every position and band: one feature a prototype,
  invariant to where (and, within the bands, at what scale) the object appears.

Parameters come from Serre et al.'s Table 1: aspect ratio γ = 0.3; filter sizes, σ, wavelengths λ,
C1 grids and steps in :data:`SERRE_BANDS`; S2's σ = 1. The default uses their first four bands (filter
sizes 7 to 21 pixels, C1 grids 8 to 14), which suit images of 176 × 144 to 640 × 480 pixels.
Prototype sizes default to their 4, 8, 12 and 16 C1 units. The S1 filters keep their square window.
Mutch & Lowe's (2006) refinements (sparse S2, lateral inhibition) are not applied.

Orientations are angles of the filter's modulation (the direction across its stripes), in degrees
counter-clockwise on screen from the image's ``x`` axis, as the rotations in ``conventions.md`` are:
the 0° filter responds to vertical edges and bars, the 90° filter to horizontal ones.

Cost, measured with 100 prototypes (25 of each default size) and the default four bands, with OpenCV
and OpenBLAS on one thread (``cv2.setNumThreads(1)``, ``OPENBLAS_NUM_THREADS=1``) on a shared 2-CPU
container, median of 5 frames: at 176 × 144 pixels (the SR4000's frame) ``features`` takes 16–25 ms
and ``s2_maps`` 25–38 ms, of which S1 and C1 are 10 ms; at 640 × 480, 260–340 ms and 360–500 ms, of
which S1 and C1 are 150–250 ms. Serre et al. work on images about 140 pixels high: resize larger
frames first. OpenBLAS's own threads help little with these thin matrix products and, on a loaded
machine, can make them several times slower.

References
----------
T. Serre, L. Wolf, S. Bileschi, M. Riesenhuber and T. Poggio, "Robust object recognition with
cortex-like mechanisms", IEEE Trans. PAMI 29(3), 2007.
J. Mutch and D. G. Lowe, "Multiclass object recognition with sparse, localized features", CVPR 2006.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .._arrays import gray, integer

ORIENTATIONS_DEG = (0.0, 45.0, 90.0, 135.0)
PROTOTYPE_SIZES = (4, 8, 12, 16)  # Serre et al.'s prototype widths, in C1 units
# The smallest image side prototypes are scaled down to: the finest band's C1 grid is then 3 × 3
# units (16 // 4 - 1), so the scaled prototypes keep three widths (1, 2 and 3 units) and the
# widest still has a spatial layout; below it every prototype would be one or two units.
MIN_SIDE = 16
ASPECT = 0.3  # Serre et al.'s γ: the Gabor envelope's minor-to-major axis ratio
# Guards the S1 division where the image is exactly flat (the patch norm is 0, and so is the dot product).
_MIN_PATCH_NORM = 1e-6


@dataclass(frozen=True)
class Band:
    """One S1/C1 scale band of Serre et al. (2007), Table 1.

    Attributes
    ----------
    sizes : tuple of 2 int
        The two S1 filter sizes, in pixels (square, odd).
    sigmas : tuple of 2 float
        The Gabor envelope's σ for each size, in pixels.
    wavelengths : tuple of 2 float
        The Gabor wavelength λ for each size, in pixels.
    grid : int
        C1's pooling neighbourhood, ``grid × grid`` S1 units (pixels).
    step : int
        C1's sampling step, in pixels: half the grid, so neighbouring C1 units overlap by half.
    """

    sizes: tuple[int, int]
    sigmas: tuple[float, float]
    wavelengths: tuple[float, float]
    grid: int
    step: int

    def __post_init__(self) -> None:
        # C1 pools 2 × 2 blocks of step × step pixels; Table 1's grids are all twice their step.
        if self.grid != 2 * self.step:
            raise ValueError(f"a band's grid must be twice its step, got grid {self.grid} and step {self.step}")


SERRE_BANDS = (
    Band((7, 9), (2.8, 3.6), (3.5, 4.6), 8, 4),
    Band((11, 13), (4.5, 5.4), (5.6, 6.8), 10, 5),
    Band((15, 17), (6.3, 7.3), (7.9, 9.1), 12, 6),
    Band((19, 21), (8.2, 9.2), (10.3, 11.5), 14, 7),
    Band((23, 25), (10.2, 11.3), (12.7, 14.1), 16, 8),
    Band((27, 29), (12.3, 13.4), (15.4, 16.8), 18, 9),
    Band((31, 33), (14.6, 15.8), (18.2, 19.7), 20, 10),
    Band((35, 37), (17.0, 18.2), (21.2, 22.8), 22, 11),
)
"""Serre et al.'s (2007) eight bands, 16 filter sizes from 7 to 37 pixels (Table 1)."""


def gabor(size: int, *, sigma: float, wavelength: float, orientation_deg: float, aspect: float = ASPECT) -> np.ndarray:
    """One S1 filter: a Gabor function made zero-mean and unit-norm.

    ``F(x, y) = exp(-(u² + γ² v²) / (2 σ²)) cos(2π u / λ)`` with ``u = x cos θ - y sin θ`` and
    ``v = x sin θ + y cos θ`` (Serre et al. 2007, eq. (1), with ``y`` down and θ counter-clockwise on
    screen), over ``x, y`` from ``-(size - 1) / 2`` to ``(size - 1) / 2``.

    Parameters
    ----------
    size : int
        Width and height of the filter, in pixels; odd, at least 3.
    sigma : float
        Envelope σ, in pixels.
    wavelength : float
        λ, in pixels.
    orientation_deg : float
        θ, the direction of modulation, in degrees.
    aspect : float
        γ, the envelope's aspect ratio.

    Returns
    -------
    ndarray of shape (size, size), float32
        Zero mean, unit Euclidean norm.
    """
    integer("size", size, low=3)
    if size % 2 == 0:
        raise ValueError(f"size must be odd, got {size}")
    for name, value in (("sigma", sigma), ("wavelength", wavelength), ("aspect", aspect)):
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise TypeError(f"{name} must be a float, got {type(value).__name__} {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    theta = math.radians(orientation_deg)
    r = np.arange(size, dtype=np.float64) - (size - 1) / 2
    y, x = np.meshgrid(r, r, indexing="ij")
    u = x * math.cos(theta) - y * math.sin(theta)
    v = x * math.sin(theta) + y * math.cos(theta)
    f = np.exp(-(u**2 + aspect**2 * v**2) / (2 * sigma**2)) * np.cos(2 * math.pi * u / wavelength)
    f -= f.mean()
    return (f / np.linalg.norm(f)).astype(np.float32)


def _gray(image: object, name: str) -> np.ndarray:
    """A uint8 camera image as float32 gray in [0, 1]."""
    return gray(image, name).astype(np.float32) / 255.0


# How many float32 values of C1 patches S2 gathers at a time: 4 MB, whatever the image's size.
_CHUNK_VALUES = 1 << 20


@dataclass(frozen=True)
class _SizeGroup:
    """The prototypes of one size, as the columns of a matrix."""

    size: int
    members: np.ndarray  # (m,) int64: their indices among all prototypes
    matrix: np.ndarray  # (s * s * 4, m) float32: each prototype's (s, s, 4) values, flattened
    sq_norms: np.ndarray  # (m,) float32: ‖P‖²

    def distances(self, level: np.ndarray) -> np.ndarray:
        """``‖X - P‖²`` for every s × s patch X of a C1 band (h, w, 4): (h - s + 1, w - s + 1, m) float32.

        Expanded as ``‖X‖² - 2 X·P + ‖P‖²`` so that the cross terms of all prototypes are one
        matrix product; rounding can make an exact match slightly negative, hence the clip at 0.
        """
        s = self.size
        windows = np.lib.stride_tricks.sliding_window_view(level, (s, s, level.shape[2]))[:, :, 0]
        rows, cols = windows.shape[:2]
        out = np.empty((rows, cols, len(self.members)), dtype=np.float32)
        chunk = max(1, _CHUNK_VALUES // (cols * self.matrix.shape[0]))
        for r in range(0, rows, chunk):
            patches = windows[r : r + chunk].reshape(-1, self.matrix.shape[0])
            d = patches @ self.matrix
            d *= -2
            d += np.einsum("ij,ij->i", patches, patches)[:, None]
            d += self.sq_norms
            np.maximum(d, 0, out=d)
            out[r : r + chunk] = d.reshape(-1, cols, len(self.members))
        return out


def _fitting_bands(c1: list[np.ndarray], size: int) -> list[int]:
    return [b for b, level in enumerate(c1) if level.shape[0] >= size and level.shape[1] >= size]


class HMAX:
    """The HMAX feature hierarchy: S1 and C1 fixed, S2 prototypes learnt by :meth:`fit_prototypes`.

    Parameters
    ----------
    n_bands : int
        How many of :data:`SERRE_BANDS` to use, from the finest: 1 to 8.
    sigma : float
        S2's tuning width σ (Serre et al.: 1).

    Examples
    --------
    >>> from egocomp.data import load_sample
    >>> _, image = load_sample()
    >>> model = HMAX().fit_prototypes([image], n=8, seed=0)
    >>> model.features(image).shape
    (8,)
    """

    def __init__(self, *, n_bands: int = 4, sigma: float = 1.0) -> None:
        integer("n_bands", n_bands, low=1, high=len(SERRE_BANDS))
        if not isinstance(sigma, (int, float)) or isinstance(sigma, bool):
            raise TypeError(f"sigma must be a float, got {type(sigma).__name__} {sigma!r}")
        if not (math.isfinite(sigma) and sigma > 0):
            raise ValueError(f"sigma must be finite and > 0, got {sigma!r}")
        self._bands = SERRE_BANDS[:n_bands]
        self._sigma = float(sigma)
        # Per band, per scale: the four orientations' filters.
        self._filters = [
            [
                [gabor(size, sigma=s, wavelength=lam, orientation_deg=theta) for theta in ORIENTATIONS_DEG]
                for size, s, lam in zip(band.sizes, band.sigmas, band.wavelengths)
            ]
            for band in self._bands
        ]
        self._set_prototypes([], np.zeros(0, np.int64), np.zeros((0, 2), np.float64), np.zeros(0, np.int64))

    # -- S1 and C1 --------------------------------------------------------------------------------

    @property
    def bands(self) -> tuple[Band, ...]:
        """The scale bands in use, finest first."""
        return self._bands

    @property
    def sigma(self) -> float:
        """S2's tuning width σ."""
        return self._sigma

    def _patch_norms(self, gray: np.ndarray) -> list[list[np.ndarray]]:
        """Per band and scale, ``1 / ‖X‖`` of the size × size patch under each filter position, float32.

        The sums of squares come from one integral image, in float64 so that flat regions sum to 0
        rather than to rounding noise; the border is reflected as ``cv2.filter2D``'s is.
        """
        pad = max(band.sizes[1] for band in self._bands) // 2
        padded = cv2.copyMakeBorder(gray, pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
        _, squares = cv2.integral2(padded, sdepth=cv2.CV_64F, sqdepth=cv2.CV_64F)
        height, width = gray.shape
        out = []
        for band in self._bands:
            scales = []
            for size in band.sizes:
                a = pad - size // 2  # the window of pixel (0, 0) starts here in the padded image
                b = a + size
                total = (
                    squares[b : b + height, b : b + width]
                    - squares[a : a + height, b : b + width]
                    - squares[b : b + height, a : a + width]
                    + squares[a : a + height, a : a + width]
                )
                scales.append((1.0 / np.sqrt(np.maximum(total, _MIN_PATCH_NORM**2))).astype(np.float32))
            out.append(scales)
        return out

    def _s1(self, gray: np.ndarray, norms: list[list[np.ndarray]], band: int, scale: int) -> np.ndarray:
        """S1 of one scale, (4, H, W) float32."""
        out = np.empty((len(ORIENTATIONS_DEG), *gray.shape), dtype=np.float32)
        for o, f in enumerate(self._filters[band][scale]):
            np.multiply(np.abs(cv2.filter2D(gray, cv2.CV_32F, f)), norms[band][scale], out=out[o])
        return out

    def s1(self, image: np.ndarray) -> np.ndarray:
        """S1 responses: every band's two scales, every orientation, at every pixel.

        Parameters
        ----------
        image : ndarray of shape (H, W) or (H, W, 3), uint8
            Gray, or BGR as OpenCV reads it.

        Returns
        -------
        ndarray of shape (2 * n_bands, 4, H, W), float32
            ``[2 b + k, o]`` is band ``b``'s scale ``k`` at orientation ``ORIENTATIONS_DEG[o]``, each
            in [0, 1]; the image border is reflected.
        """
        gray = _gray(image, "image")
        norms = self._patch_norms(gray)
        return np.stack([self._s1(gray, norms, b, k) for b in range(len(self._bands)) for k in range(2)])

    def _c1(self, gray: np.ndarray) -> list[np.ndarray]:
        """C1 per band, channel-last (h_b, w_b, 4) float32."""
        norms = self._patch_norms(gray)
        levels = []
        for b, band in enumerate(self._bands):
            s1 = np.maximum(self._s1(gray, norms, b, 0), self._s1(gray, norms, b, 1))
            rows, cols = max(gray.shape[0] // band.step - 1, 0), max(gray.shape[1] // band.step - 1, 0)
            level = np.empty((rows, cols, len(ORIENTATIONS_DEG)), dtype=np.float32)
            if rows and cols:
                # With the anchor at the kernel's corner, the dilation at (y, x) is the maximum over
                # [y, y + grid) × [x, x + grid); C1 samples it every step pixels.
                kernel = np.ones((band.grid, band.grid), dtype=np.uint8)
                for o in range(len(ORIENTATIONS_DEG)):
                    pooled = cv2.dilate(s1[o], kernel, anchor=(0, 0))
                    level[..., o] = pooled[: rows * band.step : band.step, : cols * band.step : band.step]
            levels.append(level)
        return levels

    def c1(self, image: np.ndarray) -> list[np.ndarray]:
        """C1 responses, one array a band.

        Parameters
        ----------
        image : ndarray of shape (H, W) or (H, W, 3), uint8
            Gray, or BGR.

        Returns
        -------
        list of ndarray of shape (4, h_b, w_b), float32
            Band ``b``'s unit ``(i, j)`` is the maximum of S1 over the band's two scales and over image
            rows ``[i step, i step + grid)`` and columns ``[j step, j step + grid)``, so
            ``h_b = H // step - 1`` and ``w_b = W // step - 1``.
        """
        return [level.transpose(2, 0, 1) for level in self._c1(_gray(image, "image"))]

    # -- S2 prototypes ----------------------------------------------------------------------------

    def _rf(self, band: int, size: int) -> tuple[float, int]:
        """Where S2 unit 0 of a size × size prototype in a band is centred, and its extent, in image pixels."""
        b = self._bands[band]
        extent = (size - 1) * b.step + b.grid
        return (extent - 1) / 2, extent

    def fit_prototypes(
        self, images: Sequence[np.ndarray], *, n: int, sizes: Sequence[int] = PROTOTYPE_SIZES, seed: int = 0
    ) -> HMAX:
        """Sample the S2 prototypes from the C1 of training images (Serre et al. 2007, section 2.2).

        Prototype ``k`` has size ``sizes[k % len(sizes)]``, so the sizes share ``n`` equally; its
        image is drawn uniformly, then a band in which it fits, then a position in that band. A
        prototype keeps all four orientations. Earlier prototypes are replaced.

        Parameters
        ----------
        images : sequence of ndarray of shape (H, W) or (H, W, 3), uint8
            The training images, gray or BGR; each must fit the largest size in its finest band.
        n : int
            How many prototypes, at least 1.
        sizes : sequence of int
            Prototype widths in C1 units, each at least 1.
        seed : int
            Seed of the sampling's ``numpy.random.default_rng``, at least 0.

        Returns
        -------
        HMAX
            ``self``, for chaining.
        """
        if isinstance(images, np.ndarray) or not isinstance(images, Sequence):
            raise TypeError(f"images must be a sequence (a list) of images, got {type(images).__name__}")
        if len(images) == 0:
            raise ValueError("images must hold at least one image, got none")
        integer("n", n, low=1)
        if isinstance(sizes, (str, bytes, np.ndarray)) or not isinstance(sizes, Sequence):
            raise TypeError(f"sizes must be a sequence of int, got {type(sizes).__name__}")
        if len(sizes) == 0:
            raise ValueError("sizes must hold at least one size, got none")
        for size in sizes:
            integer("each of sizes", size, low=1)
        integer("seed", seed, low=0)
        sizes = list(sizes)
        levels = []
        for i, image in enumerate(images):
            gray = _gray(image, f"images[{i}]")
            self._check_fits(gray.shape, max(sizes), f"images[{i}]")
            levels.append(self._c1(gray))

        rng = np.random.default_rng(seed)
        templates, bands, origins, sources = [], [], [], []
        for k in range(n):
            size = sizes[k % len(sizes)]
            source = int(rng.integers(len(levels)))
            fitting = _fitting_bands(levels[source], size)
            band = fitting[int(rng.integers(len(fitting)))]
            level = levels[source][band]
            i = int(rng.integers(level.shape[0] - size + 1))
            j = int(rng.integers(level.shape[1] - size + 1))
            templates.append(level[i : i + size, j : j + size].copy())
            centre, _ = self._rf(band, size)
            step = self._bands[band].step
            origins.append((j * step + centre, i * step + centre))
            bands.append(band)
            sources.append(source)
        self._set_prototypes(
            templates, np.array(bands, np.int64), np.array(origins, np.float64), np.array(sources, np.int64)
        )
        return self

    def _set_prototypes(
        self, templates: list[np.ndarray], bands: np.ndarray, origins: np.ndarray, sources: np.ndarray
    ) -> None:
        """Hold the prototypes, channel-last (s, s, 4) float32 as C1 is, and group them by size: S2
        compares each C1 patch with every prototype of its size in one matrix product."""
        self._templates = templates
        self._bands_of, self._origins, self._sources = bands, origins, sources
        self._groups = []
        for size in sorted({t.shape[0] for t in templates}):
            members = np.array([k for k, t in enumerate(templates) if t.shape[0] == size], dtype=np.int64)
            matrix = np.stack([templates[k].ravel() for k in members], axis=1)
            self._groups.append(_SizeGroup(size, members, matrix, np.einsum("ij,ij->j", matrix, matrix)))

    def scaled_sizes(self, shape: tuple[int, ...], sizes: Sequence[int] = PROTOTYPE_SIZES) -> tuple[int, ...]:
        """Prototype widths that fit the finest band's C1 grid of images of ``shape``.

        ``sizes`` as they are where the widest fits; else each scaled by the ratio of the units
        the grid offers, ``u = min(H, W) // step - 1``, to the widest, rounded up, so that the
        widest becomes ``u`` and the others keep their proportions (equal widths merge). This is
        what HMAX's scale bands do for an object seen smaller: its receptive fields shrink with it.

        Parameters
        ----------
        shape : tuple of int
            ``(H, W, ...)`` of the smallest image the prototypes must fit, at least
            :data:`MIN_SIDE` pixels each way.
        sizes : sequence of int
            The widths for images large enough, in C1 units, each at least 1.

        Returns
        -------
        tuple of int
            Distinct widths, in the order of ``sizes``.

        Raises
        ------
        ValueError
            An image side under :data:`MIN_SIDE` pixels.
        """
        if min(shape[:2]) < MIN_SIDE:
            raise ValueError(f"images must be at least {MIN_SIDE} × {MIN_SIDE} pixels, got shape {tuple(shape)}")
        for size in sizes:
            integer("each of sizes", size, low=1)
        units = min(shape[:2]) // self._bands[0].step - 1
        widest = max(sizes)
        if units >= widest:
            return tuple(sizes)
        return tuple(dict.fromkeys(math.ceil(size * units / widest) for size in sizes))

    def _check_fits(self, shape: tuple[int, ...], size: int, name: str) -> None:
        """Raise ValueError unless a size × size prototype fits the finest band of an image of shape."""
        _, extent = self._rf(0, size)
        # The finest band has H // step - 1 rows, which is at least size for H >= (size + 1) step.
        need = (size + 1) * self._bands[0].step
        if shape[0] < need or shape[1] < need:
            raise ValueError(
                f"{name} must be at least {need} × {need} pixels for prototypes of {size} C1 units "
                f"({extent} pixels), got shape {shape}"
            )

    @property
    def n_prototypes(self) -> int:
        """How many prototypes (0 before :meth:`fit_prototypes`)."""
        return len(self._templates)

    @property
    def prototypes(self) -> list[np.ndarray]:
        """The prototypes, each an ndarray of shape (4, s, s) float32 (orientation, row, column); copies."""
        return [t.transpose(2, 0, 1).copy() for t in self._templates]

    @property
    def prototype_sizes(self) -> np.ndarray:
        """ndarray of shape (n,), int64: each prototype's width ``s`` in C1 units."""
        return np.array([t.shape[0] for t in self._templates], dtype=np.int64)

    @property
    def prototype_bands(self) -> np.ndarray:
        """ndarray of shape (n,), int64: the band each prototype was sampled from."""
        return self._bands_of.copy()

    @property
    def prototype_sources(self) -> np.ndarray:
        """ndarray of shape (n,), int64: the index, in the training images, each was sampled from."""
        return self._sources.copy()

    @property
    def prototype_origins(self) -> np.ndarray:
        """ndarray of shape (n, 2), float64: ``(x, y)``, in its training image's pixels, of the centre
        of each prototype's receptive field."""
        return self._origins.copy()

    @property
    def prototype_extent(self) -> np.ndarray:
        """ndarray of shape (n,), int64: the width and height, in image pixels, of each prototype's
        receptive field in the band it was sampled from: ``(s - 1) step + grid``. A box of this size
        centred on a peak of :meth:`s2_maps` outlines what the prototype matched."""
        return np.array(
            [self._rf(int(b), t.shape[0])[1] for b, t in zip(self._bands_of, self._templates)], dtype=np.int64
        )

    # -- S2 and C2 --------------------------------------------------------------------------------

    def _prepared(self, image: np.ndarray) -> list[np.ndarray]:
        if not self._templates:
            raise ValueError("HMAX has no prototypes: call fit_prototypes (or from_arrays) first")
        gray = _gray(image, "image")
        self._check_fits(gray.shape, max(t.shape[0] for t in self._templates), "image")
        return self._c1(gray)

    def _scale(self, size: int) -> float:
        """``2 σ² α`` with ``α = (s / 4)²``: the S2 Gaussian's denominator for prototypes of size s."""
        return 2 * self._sigma**2 * (size / 4) ** 2

    def features(self, image: np.ndarray) -> np.ndarray:
        """C2 features: each prototype's best S2 response anywhere in the image, at any band.

        Parameters
        ----------
        image : ndarray of shape (H, W) or (H, W, 3), uint8
            Gray, or BGR; large enough for the largest prototype in the finest band.

        Returns
        -------
        ndarray of shape (n,), float64
            ``max over bands and positions of exp(-‖X - P_k‖² / (2 σ² α_k))``, in (0, 1].

        Raises
        ------
        ValueError
            Before :meth:`fit_prototypes`, or for an image too small.
        """
        levels = self._prepared(image)
        nearest = np.full(len(self._templates), np.inf)
        for group in self._groups:
            for b in _fitting_bands(levels, group.size):
                # exp is monotonic: the best response is that of the smallest distance.
                closest = group.distances(levels[b]).min(axis=(0, 1))
                nearest[group.members] = np.minimum(nearest[group.members], closest)
        scales = np.array([self._scale(t.shape[0]) for t in self._templates])
        return np.exp(-nearest / scales)

    def s2_maps(self, image: np.ndarray) -> np.ndarray:
        """S2 responses on the image's pixel grid, for localising what each prototype matched.

        Each band's S2 map is resampled bilinearly so that every unit sits at the centre of its
        receptive field in the image, then the maximum is taken over bands. Pixels where no unit of
        any band is centred nearby (within a step of the image border's units) are 0.

        Parameters
        ----------
        image : ndarray of shape (H, W) or (H, W, 3), uint8
            Gray, or BGR; large enough for the largest prototype in the finest band.

        Returns
        -------
        ndarray of shape (n, H, W), float32
            In [0, 1]; the maximum of ``maps[k]`` is at most ``features(image)[k]``, and equals it
            where that maximum falls on a unit's centre.

        Raises
        ------
        ValueError
            Before :meth:`fit_prototypes`, or for an image too small.
        """
        levels = self._prepared(image)
        height, width = image.shape[:2]
        out = np.zeros((len(self._templates), height, width), dtype=np.float32)
        for group in self._groups:
            for b in _fitting_bands(levels, group.size):
                distances = np.ascontiguousarray(group.distances(levels[b]).transpose(2, 0, 1))
                s2 = np.exp(distances * np.float32(-1 / self._scale(group.size)))
                centre, _ = self._rf(b, group.size)
                step = self._bands[b].step
                to_image = np.array([[step, 0.0, centre], [0.0, step, centre]])
                for k, response in zip(group.members, s2):
                    resampled = cv2.warpAffine(
                        response, to_image, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
                    )
                    np.maximum(out[k], resampled, out=out[k])
        return out

    # -- persistence ------------------------------------------------------------------------------

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The model as plain arrays, for ``numpy.savez`` (loadable with ``allow_pickle=False``).

        Returns
        -------
        dict of str to ndarray
            ``n_bands`` and ``sigma`` (0-d), ``prototype_sizes``, ``prototype_bands``,
            ``prototype_sources`` (n,) int64, ``prototype_origins`` (n, 2) float64 and
            ``prototype_values`` (sum of 4 s², float32): the prototypes' (s, s, 4) values, flattened
            and concatenated.
        """
        values = [t.ravel() for t in self._templates]
        return {
            "n_bands": np.array(len(self._bands), dtype=np.int64),
            "sigma": np.array(self._sigma, dtype=np.float64),
            "prototype_sizes": self.prototype_sizes,
            "prototype_bands": self.prototype_bands,
            "prototype_sources": self.prototype_sources,
            "prototype_origins": self.prototype_origins,
            "prototype_values": np.concatenate(values) if values else np.zeros(0, dtype=np.float32),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> HMAX:
        """Rebuild a model saved by :meth:`to_arrays`.

        Parameters
        ----------
        arrays : mapping of str to ndarray
            :meth:`to_arrays`'s keys (an ``NpzFile`` will do).

        Returns
        -------
        HMAX
            A model whose features equal the saved one's.
        """
        keys = ("n_bands", "sigma", "prototype_sizes", "prototype_bands", "prototype_sources", "prototype_origins")
        missing = [key for key in (*keys, "prototype_values") if key not in arrays]
        if missing:
            raise ValueError(f"arrays lacks {', '.join(missing)}")
        model = cls(n_bands=int(arrays["n_bands"]), sigma=float(arrays["sigma"]))
        sizes = np.asarray(arrays["prototype_sizes"], dtype=np.int64)
        bands = np.asarray(arrays["prototype_bands"], dtype=np.int64)
        sources = np.asarray(arrays["prototype_sources"], dtype=np.int64)
        origins = np.asarray(arrays["prototype_origins"], dtype=np.float64)
        values = np.asarray(arrays["prototype_values"], dtype=np.float32)
        n = len(sizes)
        if sizes.shape != (n,) or bands.shape != (n,) or sources.shape != (n,) or origins.shape != (n, 2):
            raise ValueError(
                f"arrays' prototype fields must be (n,) and (n, 2) for one n, got sizes {sizes.shape}, "
                f"bands {bands.shape}, sources {sources.shape}, origins {origins.shape}"
            )
        if np.any(sizes < 1) or np.any(bands < 0) or np.any(bands >= len(model._bands)):
            raise ValueError(f"arrays' prototype_sizes must be >= 1 and prototype_bands in [0, {len(model._bands)})")
        if values.shape != (int(np.sum(4 * sizes**2)),):
            raise ValueError(
                f"arrays' prototype_values must hold {int(np.sum(4 * sizes**2))} values for the sizes, "
                f"got shape {values.shape}"
            )
        ends = np.cumsum(4 * sizes**2)
        templates = [chunk.reshape(s, s, 4).copy() for chunk, s in zip(np.split(values, ends[:-1]), sizes)]
        model._set_prototypes(templates, bands, origins, sources)
        return model
