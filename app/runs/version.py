"""The code version stored with every run: the package version and, when running from a git
checkout, the commit (with ``+dirty`` when the tree has uncommitted changes). An installed
package (no ``.git`` beside it) reports its version alone."""

from __future__ import annotations

import subprocess
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[2]  # the repository, when this is a checkout


@lru_cache(maxsize=1)
def code_version() -> str:
    try:
        v = version("evolab")
    except PackageNotFoundError:
        v = "0+unknown"
    if not (CHECKOUT / ".git").exists():
        return v
    try:
        git = ["git", "-C", str(CHECKOUT)]
        sha = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5)
        if sha.returncode == 0 and sha.stdout.strip():
            dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                   text=True, timeout=5)
            v += f"+g{sha.stdout.strip()}" + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return v
