"""Test helpers shared by the sweep tests of both backends."""

from __future__ import annotations

import json
from pathlib import Path

from pyoppt.running.recording import read_jsonl


def busy_worker(runs: Path) -> dict | None:
    """The status of the first combination under ``runs`` that is running and a few steps into
    its records (a worker worth killing), or None."""
    for st_file in runs.rglob("status.json") if runs.exists() else []:
        try:
            st = json.loads(st_file.read_text())
        except json.JSONDecodeError:  # being written
            continue
        steps = st_file.parent / "steps.jsonl"
        if st.get("state") == "running" and steps.exists() and len(read_jsonl(steps)) > 3:
            return st
    return None


def sigint_blocked(_: int) -> bool:
    """In a pool worker: whether SIGINT is in the signal mask it started with."""
    import signal

    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
