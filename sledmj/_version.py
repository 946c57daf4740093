"""Single source of the package version (kept equal to pyproject.toml), and the checkout's commit."""

from __future__ import annotations

import subprocess
from pathlib import Path

__version__ = "0.1.0"

_ROOT = Path(__file__).resolve().parents[1]


def git_commit() -> str:
    """Short hash of the commit checked out where sledmj runs from, or "" outside a git checkout.

    Result files record it, so a number can be traced to the code that made it. It names HEAD
    even when the working tree has uncommitted changes.
    """
    if not (_ROOT / ".git").exists():
        return ""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=_ROOT, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ""
    except (OSError, subprocess.TimeoutExpired):
        return ""
