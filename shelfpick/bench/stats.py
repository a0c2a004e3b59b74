"""Summary statistics shared by every benchmark table."""

from __future__ import annotations

import math
import re

import numpy as np


def quantile(values, q: float) -> float | None:
    return float(np.quantile(values, q)) if len(values) else None


def mean_std(values) -> tuple[float | None, float | None]:
    if not len(values):
        return None, None
    arr = np.asarray(values, dtype=float)
    return float(arr.mean()), float(arr.std(ddof=1)) if len(arr) > 1 else 0.0


def fmt(value, digits: int = 2, scale: float = 1.0, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value * scale:.{digits}f}{unit}"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def failure_causes(rows: list[dict]) -> dict[str, int]:
    """Failed runs counted by the last clause of their cause once its parenthesised details are
    dropped (the kind, without the object or the search's own figures)."""
    causes: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            text = r["cause"] or "?"
            while (plain := re.sub(r"\([^()]*\)", "", text)) != text:  # innermost first
                text = plain
            kind = text.split(":")[-1].strip()[:60] or "?"
            causes[kind] = causes.get(kind, 0) + 1
    return causes


def success_where_reachable(rows: list[dict], reachable) -> tuple[int, float | None]:
    """(episodes whose scene the arm can take the target in at all, success rate over those).

    `reachable(row)` says so per episode; benchmarks check it only after a failure (a success
    proves it), with the target alone in the shelf at its true pose."""
    sel = [r for r in rows if reachable(r)]
    return len(sel), (sum(bool(r["success"]) for r in sel) / len(sel) if sel else None)


def cause_lines(summary: list[dict]) -> str:
    """The 'Failure causes' list under a table, one line per (algorithm, N) that had failures."""
    lines = [
        f"- {s['algorithm']} N={s['n']}: " + ", ".join(f"{k} ({v})" for k, v in s["failure_causes"].items())
        for s in summary
        if s["failure_causes"]
    ]
    return "\n\nFailure causes:\n" + "\n".join(lines) if lines else ""
