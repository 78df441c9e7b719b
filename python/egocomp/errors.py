"""egocomp's exceptions, declared once in the Rust core and re-exported here.

Bad arguments raise the built-in ``TypeError`` or ``ValueError``; a frame pair that cannot be
estimated is not an exception but a :class:`~egocomp.Motion` with ``ok=False``.
"""

from ._core import EgocompError, InternalError

__all__ = ["EgocompError", "InternalError"]
