"""A digest of the package's sources: what a result or a cached walk was computed with."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

#: Folders of the package whose sources do not change an episode (they run it, or report it).
_NOT_IN_DIGEST = ("sweep", "commands")


@functools.cache
def code_digest() -> str:
    """A digest of the package's sources and specs that episodes depend on (all but the
    sweep runner's and the commands'): the ``code`` column, 12 hex digits of it."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted([*root.rglob("*.py"), *root.rglob("*.stl")]):
        if path.relative_to(root).parts[0] in _NOT_IN_DIGEST:
            continue
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()
