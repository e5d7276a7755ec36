"""Compare two ``results/`` trees file by file: the evidence that a refactor changed no output.

Every file (logs and benchmarks excepted) is compared byte for byte. A JSON or CSV file
that differs is compared again without its ``cpu_s`` values (timings); any other difference
is listed with the keys whose values differ and their largest relative difference.

    python benchmarks/compare_results.py BEFORE/results AFTER/results

Exits 1 when a file differs in more than ``cpu_s`` or is in one tree only.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from pathlib import Path

SKIPPED = ("logs", "benchmarks")


def _files(root: Path) -> set[Path]:
    return {
        p.relative_to(root)
        for p in root.rglob("*")
        if p.is_file() and p.relative_to(root).parts[0] not in SKIPPED
    }


def _records(path: Path, data: bytes):
    """The file as plain values: a JSON object, or the CSV as a list of rows."""
    if path.suffix == ".json":
        return json.loads(data)
    if path.suffix == ".csv":
        return list(csv.DictReader(io.StringIO(data.decode())))
    return None


def _without_timings(obj):
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if k != "cpu_s"}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def _value_differences(a, b, key: str = "") -> list[str]:
    """``key: before -> after (rel. difference)`` for each differing leaf value."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = list(dict.fromkeys([*a, *b]))
        return [d for k in keys for d in _value_differences(a.get(k), b.get(k), f"{key}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _value_differences(x, y, f"{key}[{i}]")
        ]
    if a == b:
        return []
    try:
        x, y = float(a), float(b)
        rel = abs(x - y) / max(abs(x), abs(y)) if math.isfinite(x - y) and (x or y) else math.inf
        return [f"{key.lstrip('.')}: {a!r} -> {b!r} (rel. {rel:.2g})"]
    except (TypeError, ValueError):
        return [f"{key.lstrip('.')}: {a!r} -> {b!r}"]


def compare(before: Path, after: Path) -> tuple[dict[str, list[str]], list[str]]:
    """(counts by outcome, report lines)."""
    fa, fb = _files(before), _files(after)
    outcome: dict[str, list[str]] = {"identical": [], "cpu_s only": [], "different": []}
    lines = [
        f"only in {before}: {sorted(map(str, fa - fb))}",
        f"only in {after}: {sorted(map(str, fb - fa))}",
    ]
    for rel in sorted(fa & fb):
        x, y = (before / rel).read_bytes(), (after / rel).read_bytes()
        if x == y:
            outcome["identical"].append(str(rel))
            continue
        rx, ry = _records(rel, x), _records(rel, y)
        if rx is not None and _without_timings(rx) == _without_timings(ry):
            outcome["cpu_s only"].append(str(rel))
            continue
        outcome["different"].append(str(rel))
        lines.append(f"DIFF {rel}")
        if rx is not None:
            lines.extend(
                f"  {d}" for d in _value_differences(_without_timings(rx), _without_timings(ry))
            )
    n = len(fa & fb)
    counts = ", ".join(f"{len(v)} {k}" for k, v in outcome.items())
    lines.insert(0, f"{n} files in both: {counts}")
    lines.append(f"cpu_s only: {outcome['cpu_s only']}")
    if fa ^ fb:
        outcome["different"].extend(sorted(map(str, fa ^ fb)))
    return outcome, lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    args = parser.parse_args()
    outcome, lines = compare(args.before, args.after)
    print("\n".join(lines))
    return 1 if outcome["different"] else 0


if __name__ == "__main__":
    sys.exit(main())
