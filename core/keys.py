"""Content keys: the name of a stored result derived from everything that determines it, so
that a campaign started again finds and reuses what it already made."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping


def content_key(determined_by: Mapping, length: int = 16) -> str:
    """The first ``length`` hex digits of the SHA-256 of ``determined_by`` as sorted JSON."""
    text = json.dumps(determined_by, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:length]
