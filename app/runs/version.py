"""The code version stored with every run: the package version and, when running from a git
checkout, the commit (with ``+dirty`` when the tree has uncommitted changes). An installed
package (no ``.git`` beside it) reports its version alone. Also stored: the platform a run
was simulated on (:func:`platform_fingerprint`, what drift checks compare)."""

from __future__ import annotations

import platform
import subprocess
import sys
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


def _version(dist: str) -> str | None:
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


@lru_cache(maxsize=1)
def _fingerprint() -> tuple:
    import dartpy
    import numpy as np

    return (("dartpy", getattr(dartpy, "__version__", None) or _version("dartpy")), ("numpy", np.__version__),
            ("python", platform.python_version()), ("implementation", sys.implementation.name),
            ("platform", platform.platform()), ("machine", platform.machine()), ("cpu", cpu_features()))


def cpu_features() -> str:
    """The CPU's SIMD features numpy dispatches on (e.g. ``AVX2 FMA3``; AVX-512 adds its own
    code paths): two machines of one architecture with different features may differ in a
    trajectory's last bits (numpy's and libm's vectorised functions round differently)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # pragma: no cover - another numpy layout
        return "unknown"
    return " ".join(sorted(k for k, on in features.items() if on))


def platform_fingerprint() -> dict:
    """What a trajectory's last bits may depend on: the physics engine and numpy versions,
    the interpreter, the OS, the CPU architecture and its SIMD features."""
    return dict(_fingerprint())
