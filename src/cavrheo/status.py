"""Per-sample status: each stage's record says ``ok``, ``flagged`` or ``failed`` and why.

A stage's JSON side file carries ``status`` (``ok``, ``flagged`` or ``failed``) and
``reason``; :func:`merge_status` combines them down the chain so that the worst status
and every reason reach ``results/samples.csv``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["STATUS_ORDER", "merge_status"]

STATUS_ORDER = {"ok": 0, "flagged": 1, "failed": 2}


def merge_status(records: Iterable[Mapping[str, Any]]) -> tuple[str, str]:
    """Worst status and the joined reasons of several stage records.

    Parameters
    ----------
    records
        Mappings with optional ``status`` and ``reason`` keys.

    Returns
    -------
    (status, reason)
        ``status`` is the worst of ``ok`` < ``flagged`` < ``failed``; ``reason`` joins the
        distinct non-empty reasons with "; ".
    """
    status = "ok"
    reasons: list[str] = []
    for record in records:
        this = record.get("status") or "ok"
        if STATUS_ORDER[this] > STATUS_ORDER[status]:
            status = this
        reason = record.get("reason") or ""
        if reason and reason not in reasons:
            reasons.append(reason)
    return status, "; ".join(reasons)
