"""Where codesign keeps compiled artefacts and reusable data ($CODESIGN_CACHE)."""
from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """The cache folder: $CODESIGN_CACHE, else ~/.cache/codesign."""
    return Path(os.environ.get("CODESIGN_CACHE", Path.home() / ".cache" / "codesign"))
