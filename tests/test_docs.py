"""The docs' conventions begin with the shared file, byte for byte.

``docs/conventions.md`` is ``CONVENTIONS.md`` of the shared directory beside the repository
(``<repo>/../shared``), so that the site carries them, followed by the sections only egocomp has
(its 6-DoF pose); this test keeps every word of the shared file there, in its place. A missing
shared directory is an error, not a skip, as for the test data.
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "CONVENTIONS.md"
COPY = REPO / "docs" / "conventions.md"


def test_docs_conventions_begin_with_the_shared_conventions():
    if not SHARED.is_file():
        pytest.fail(
            f"the shared conventions are not at {SHARED}: check out the shared directory beside the repository",
            pytrace=False,
        )
    shared = SHARED.read_bytes()
    if not COPY.read_bytes().startswith(shared):
        pytest.fail(f"{COPY} does not begin with {SHARED}: copy it again, keeping egocomp's sections", pytrace=False)
    assert COPY.read_bytes()[len(shared) :].startswith(b"\n## "), "egocomp's sections follow as sections"
