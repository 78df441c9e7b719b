"""The one registry of the methods ``egocomp evaluate`` scores and ``egocomp bench`` times.

A :class:`Method` is a name and how to run it: which estimator (the Rust core with a configuration,
the NumPy reference, or an OpenCV baseline of :mod:`egocomp.lab.baselines`), and how the benchmark
drives it over a sequence (pair by pair, or as a stream, a whole sequence or two threads). Both
tools read the same names from :data:`METHODS`; each name means the same thing in both.

The evaluation scores estimates pair by pair, so it takes the methods that run pair by pair
(:data:`EVALUATION`, all of them by default). The benchmark takes every method and by default
times :data:`BENCH`. ``"egocomp-type2"`` is an alias of ``"egocomp"`` (the default configuration
is type 2).

Importing this module needs neither OpenCV nor SciPy: a baseline imports them when it first runs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..config import EstimatorConfig
from ..estimator import Estimator, estimate_motion
from ..motion import Motion

__all__ = ["ALIASES", "BENCH", "EVALUATION", "METHODS", "Method", "config", "estimate", "get", "resolve"]

# How the benchmark drives a method over a sequence of frames.
PAIRS = "pairs"  # estimate each pair k − 1 → k, then compensate frame k (the evaluation's way too)
STREAM = "stream"  # egocomp.Stabilizer.process on each frame, which compensates onto the first
SEQUENCE = "sequence"  # egocomp.estimate_sequence over every pair, then compensate each frame
SEQUENCE_ESTIMATE = "sequence-estimate"  # egocomp.estimate_sequence alone
TWO_THREADS = "two-threads"  # two Python threads each estimating and compensating every pair
RUNS = (PAIRS, STREAM, SEQUENCE, SEQUENCE_ESTIMATE, TWO_THREADS)


@dataclass(frozen=True)
class Method:
    """One method: a name, its estimator and how the benchmark drives it.

    Attributes
    ----------
    name : str
    summary : str
        One line for the tables' notes and the docs.
    estimator : {"egocomp", "reference", "baseline"}
        The Rust core (``egocomp.estimate_motion``), the NumPy reference
        (``egocomp.reference.estimate_motion``), or the baseline of the same name
        (``egocomp.lab.baselines.estimate``).
    config : callable returning EstimatorConfig, optional
        The configuration of ``"egocomp"`` and ``"reference"`` methods; None for a baseline.
    run : str
        How the benchmark drives it (one of :data:`RUNS`). Only ``"pairs"`` methods are scored
        by the evaluation: the others estimate exactly what ``"egocomp"`` does, and differ only
        in how the work is spread over time and threads.
    bench : bool
        Whether ``egocomp bench`` times it by default.
    images : bool
        Whether the Rust core is given the pair's images too (``prev_image``, ``curr_image``).
    """

    name: str
    summary: str
    estimator: str
    config: Optional[Callable[[], EstimatorConfig]] = None
    run: str = PAIRS
    bench: bool = False
    images: bool = False

    def __post_init__(self) -> None:
        if self.estimator not in ("egocomp", "reference", "baseline"):
            raise ValueError(f"unknown estimator {self.estimator!r} of method {self.name!r}")
        if (self.config is None) != (self.estimator == "baseline"):
            raise ValueError(f"method {self.name!r}: a config is for egocomp and reference methods only")
        if self.images and self.estimator != "egocomp":
            raise ValueError(f"method {self.name!r}: only the Rust core's methods are given the images")
        if self.run not in RUNS:
            raise ValueError(f"unknown run {self.run!r} of method {self.name!r}; the runs are {', '.join(RUNS)}")

    @property
    def per_pair(self) -> bool:
        """Estimated pair by pair, so the evaluation can score it."""
        return self.run == PAIRS

    @property
    def parallel(self) -> bool:
        """Runs on two threads at once (the benchmark wakes the cores before timing it)."""
        return self.run in (SEQUENCE, SEQUENCE_ESTIMATE, TWO_THREADS)


def _register(*methods: Method) -> dict[str, Method]:
    return {m.name: m for m in methods}


METHODS: dict[str, Method] = _register(
    Method("egocomp", "the Rust core, EstimatorConfig(), depth only", "egocomp", EstimatorConfig, bench=True),
    Method(
        "egocomp-image",
        "the Rust core, EstimatorConfig(), given the gray images too",
        "egocomp",
        EstimatorConfig,
        bench=True,
        images=True,
    ),
    Method(
        "egocomp-type1", "EstimatorConfig(fuzziness='type1')", "egocomp", lambda: EstimatorConfig(fuzziness="type1")
    ),
    Method("egocomp-paper", "EstimatorConfig.paper(), the paper as written", "egocomp", EstimatorConfig.paper),
    Method(
        "egocomp-stabilizer",
        "egocomp.Stabilizer.process(depth, gray) frame by frame, compensating onto the first frame",
        "egocomp",
        EstimatorConfig,
        STREAM,
        bench=True,
    ),
    Method(
        "egocomp-sequence",
        "egocomp.estimate_sequence (the pairs in parallel), then each frame compensated",
        "egocomp",
        EstimatorConfig,
        SEQUENCE,
        bench=True,
    ),
    Method(
        "egocomp-sequence-estimate",
        "egocomp.estimate_sequence alone, without compensating",
        "egocomp",
        EstimatorConfig,
        SEQUENCE_ESTIMATE,
        bench=True,
    ),
    Method(
        "egocomp-2-python-threads",
        "two Python threads each estimating and compensating every pair",
        "egocomp",
        EstimatorConfig,
        TWO_THREADS,
        bench=True,
    ),
    Method(
        "egocomp-seed",
        "the default's paper-derived estimate alone: full size, no alignment",
        "egocomp",
        lambda: EstimatorConfig(max_pixels=0, refine=False),
        bench=True,
    ),
    Method(
        "egocomp-full-size",
        "EstimatorConfig(max_pixels=0): estimated and aligned on the frame itself",
        "egocomp",
        lambda: EstimatorConfig(max_pixels=0),
    ),
    Method(
        "egocomp-no-prior",
        "EstimatorConfig(refine_prior=False): no start from the last pair's motion",
        "egocomp",
        lambda: EstimatorConfig(refine_prior=False),
    ),
    Method(
        "egocomp-no-seed",
        "EstimatorConfig(refine_seed=False): no start from the paper's estimate",
        "egocomp",
        lambda: EstimatorConfig(refine_seed=False),
    ),
    Method(
        "egocomp-reference",
        "the NumPy reference (egocomp.reference) of the default's paper-derived estimate",
        "reference",
        lambda: EstimatorConfig(max_pixels=0, refine=False),
        bench=True,
    ),
    Method("sift-disparity", "OpenCV SIFT on the disparity, rigid RANSAC", "baseline", bench=True),
    Method("sift-gray", "OpenCV SIFT on the gray image, rigid RANSAC", "baseline"),
    Method("orb", "OpenCV ORB on the gray image, rigid RANSAC", "baseline", bench=True),
    Method("ecc", "OpenCV findTransformECC, Euclidean", "baseline", bench=True),
    Method("icp", "2-D point-to-point ICP on the depth edges", "baseline", bench=True),
    Method("phase-correlation", "OpenCV phaseCorrelate (translation only)", "baseline"),
)
ALIASES = {"egocomp-type2": "egocomp"}
EVALUATION: tuple[str, ...] = tuple(name for name, m in METHODS.items() if m.per_pair)
BENCH: tuple[str, ...] = tuple(name for name, m in METHODS.items() if m.bench)


def get(name: str) -> Method:
    """The method of a name (or an alias); ``ValueError`` naming the methods if there is none."""
    method = METHODS.get(ALIASES.get(name, name)) if isinstance(name, str) else None
    if method is None:
        raise ValueError(f"unknown method {name!r}; the methods are {', '.join(METHODS)}")
    return method


def resolve(names: Iterable[str], *, per_pair: bool = False) -> tuple[str, ...]:
    """The methods' names with aliases resolved, in order, each once.

    Parameters
    ----------
    names : iterable of str
    per_pair : bool
        Accept only the methods the evaluation can score (:data:`EVALUATION`).

    Raises
    ------
    ValueError
        A name that is not a method (or not one estimated pair by pair), naming it and the choices.
    """
    out = []
    for name in names:
        method = get(name)
        if per_pair and not method.per_pair:
            raise ValueError(
                f"method {name!r} is not estimated pair by pair (only egocomp bench times it); "
                f"the methods here are {', '.join(EVALUATION)}"
            )
        out.append(method.name)
    return tuple(dict.fromkeys(out))


@functools.cache
def _config(name: str) -> EstimatorConfig:
    make = METHODS[name].config
    if make is None:
        raise ValueError(f"method {name!r} is a baseline and has no EstimatorConfig")
    return make()


def config(name: str) -> EstimatorConfig:
    """The configuration of an egocomp or reference method (built once a process)."""
    return _config(get(name).name)


def estimator(name: str) -> Estimator | None:
    """An estimator of the method's configuration for one stream, if the Rust core runs it."""
    return Estimator(config(name)) if get(name).estimator == "egocomp" else None


def estimate(
    name: str,
    prev_depth: np.ndarray,
    curr_depth: np.ndarray,
    prev_image: np.ndarray,
    curr_image: np.ndarray,
    *,
    estimator: Estimator | None = None,
) -> Motion:
    """One method's estimate of the motion from the previous frame to the current one.

    Parameters
    ----------
    name : str
        Any of :data:`METHODS`; those not estimated pair by pair estimate as ``"egocomp"`` does.
    prev_depth, curr_depth : ndarray of shape (H, W), uint8
    prev_image, curr_image : ndarray of shape (H, W) or (H, W, 3), uint8
        The matching images (the image-based baselines and the methods with ``images`` read
        them).
    estimator : Estimator, optional
        For the Rust core's methods: the estimator of the stream the pair belongs to (its
        configuration must be the method's); without one, :func:`egocomp.estimate_motion`.

    Returns
    -------
    Motion
        Whatever the method raises propagates.
    """
    method = get(name)
    if method.estimator == "egocomp":
        prev, curr = (prev_image, curr_image) if method.images else (None, None)
        if estimator is not None:
            return estimator.estimate(prev_depth, curr_depth, prev_image=prev, curr_image=curr)
        return estimate_motion(prev_depth, curr_depth, config=_config(method.name), prev_image=prev, curr_image=curr)
    if method.estimator == "reference":
        from .. import reference

        r = reference.estimate_motion(prev_depth, curr_depth, config=_config(method.name))
        return Motion(
            r.rotation_deg,
            r.tx,
            r.ty,
            confidence=r.confidence,
            n_objects=r.n_objects,
            n_estimates=r.n_estimates,
            n_inliers=r.n_inliers,
            failure=r.failure,
            shape=prev_depth.shape,
        )
    from . import baselines  # OpenCV, and SciPy for ICP, only when a baseline runs

    return baselines.estimate(method.name, prev_depth, curr_depth, prev_image, curr_image)
