"""The docs' copy of the conventions is the shared file, byte for byte.

``docs/conventions.md`` is a copy of ``CONVENTIONS.md`` in the shared directory beside the
repository (``<repo>/../shared``), so that the site carries them; this test keeps the two equal. A
missing shared directory is an error, not a skip, as for the test data.
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "CONVENTIONS.md"
COPY = REPO / "docs" / "conventions.md"


def test_docs_conventions_are_the_shared_conventions():
    if not SHARED.is_file():
        pytest.fail(
            f"the shared conventions are not at {SHARED}: check out the shared directory beside the repository",
            pytrace=False,
        )
    if COPY.read_bytes() != SHARED.read_bytes():
        pytest.fail(f"{COPY} differs from {SHARED}: copy it again (cp {SHARED} {COPY})", pytrace=False)
