"""Whether a solve's answer may be acted on: converged, and verified by its re-simulation (what export, the
set-points, the sizing and the demo check before they use one, and what keeps a good answer from being
replaced by a failed one)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def status_problem(record: dict[str, Any]) -> str | None:
    """Why a solve's answer may not be acted on (unconverged or unverified), or None."""
    if not record.get("converged"):
        return f"an unconverged solve (IPOPT status {record.get('status')!r})"
    verification = record.get("verification")
    if not isinstance(verification, dict) or not verification.get("passed"):
        message = verification.get("message", "") if isinstance(verification, dict) else ""
        return "a solve that failed verification" + (f" ({message})" if message else "")
    return None


def is_verified(record: dict[str, Any]) -> bool:
    """A record of a converged solve whose re-simulation verified it: an answer a user may act on."""
    return status_problem(record) is None


def holds_verified_solution(folder: Path) -> bool:
    """Whether ``folder`` already holds a verified solve (its solution.json says converged and verified)."""
    try:
        return is_verified(json.loads((Path(folder) / "solution.json").read_text()))
    except (OSError, ValueError, AttributeError):
        return False
