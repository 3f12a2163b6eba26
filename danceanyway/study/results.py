"""``study results``: the paper's table, Fig. 6, paired tests, exclusions, demographics, raw CSV.

Which responses count (the paper "discounts responses that failed our validation checks"): a
participant is excluded when they answered the attention item wrongly (or not at all), when any
of their dances was played for less than the study's ``min_watch`` seconds, or when they did not
rate every dance. The excluded are listed with the reason; their answers stay in the CSV.

Paired tests: for each aspect and each pair of methods, the Wilcoxon signed-rank test on the
two methods' ratings of the same song by the same participant (two-sided; pairs with equal
ratings dropped, scipy's default), p-values Holm-corrected over the pairs of that aspect.
"""

from __future__ import annotations

import csv
import html
import io
import json
import os
import re
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import wilcoxon

from ..io import atomic_path, atomic_write_text
from ..errors import DatasetError
from .manifest import item_index, load_manifest
from .store import DB_NAME, Store

ASPECTS = (("quality", "Motion quality"), ("sync", "Synchronization"))


def summarize(manifest: dict[str, Any], store: Store) -> dict[str, Any]:
    """Every number of the results (module docstring) as a JSON-able dict."""
    items = item_index(manifest)
    answers = store.answers()
    _check_answers_match(answers, items, store)
    people = {p["id"]: p for p in store.participants()}
    excluded = _exclusions(manifest, people, answers)
    kept = [a for a in answers if a[0] not in excluded]
    methods = manifest["methods"]
    table = {m: _scores([a for a in kept if items[a[1]][1] == m]) for m in methods}
    return {
        "participants": len(people), "included": len(people) - len(excluded),
        "excluded": [{"participant": p, "reason": r} for p, r in excluded.items()],
        "table": table, "tests": {aspect: _paired_tests(kept, items, methods, aspect) for aspect, _ in ASPECTS},
        "demographics": _demographics([people[p] for p in people if p not in excluded]),
    }


def _check_answers_match(answers: list[tuple], items: dict[str, Any], store: Store) -> None:
    """DatasetError, naming the files, if answers rate items the manifest no longer lists (it
    was edited, or another study's database was copied in)."""
    unknown = sorted({a[1] for a in answers} - set(items))
    if unknown:
        raise DatasetError(f"{store.path}: {len(unknown)} rated item(s) are not in the study's manifest "
                           f"(first: {unknown[0]}); restore the manifest the answers were given for")


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the given order."""
    m = len(pvalues)
    order = np.argsort(pvalues)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted.tolist()


def write_results(study: str | os.PathLike, out: str | os.PathLike | None = None) -> dict[str, Any]:
    """``results.md``, ``results.json``, ``distributions.png`` and ``answers.csv`` into ``out``
    (default ``STUDY/results``); returns the summary."""
    study = Path(study)
    manifest = load_manifest(study)
    store = Store(study / DB_NAME)
    summary = summarize(manifest, store)
    out = Path(out) if out is not None else study / "results"
    atomic_write_text(out / "results.json", json.dumps(summary, indent=1) + "\n")
    atomic_write_text(out / "answers.csv", _csv(manifest, store, {e["participant"] for e in summary["excluded"]}))
    _figure(out / "distributions.png", summary)
    atomic_write_text(out / "results.md", _markdown(summary))
    return summary


def _exclusions(manifest: dict[str, Any], people: dict[str, dict], answers: list[tuple]) -> dict[str, str]:
    n_items = sum(len(s["items"]) for s in manifest["songs"])
    by_person: dict[str, list[tuple]] = {}
    for a in answers:
        by_person.setdefault(a[0], []).append(a)
    out = {}
    for pid, p in people.items():
        mine = by_person.get(pid, [])
        if len(mine) < n_items:
            out[pid] = f"incomplete ({len(mine)} of {n_items} dances rated)"
        elif p["attention_given"] != p["attention_answer"]:
            out[pid] = "failed the attention check"
        elif any(a[4] < manifest["min_watch"] for a in mine):
            out[pid] = f"watched a dance for less than {manifest['min_watch']:g} s"
    return out


def _scores(rows: list[tuple]) -> dict[str, Any]:
    out: dict[str, Any] = {"n": len(rows)}
    for aspect, column in (("quality", 2), ("sync", 3)):
        values = np.array([r[column] for r in rows], dtype=float)
        out[aspect] = {
            "mean": float(values.mean()) if len(values) else None,
            "sd": float(values.std(ddof=1)) if len(values) > 1 else None,
            "share_3_or_more": float((values >= 3).mean()) if len(values) else None,
            "counts": [int((values == k).sum()) for k in range(1, 6)],
        }
    return out


def _paired_tests(kept: list[tuple], items: dict, methods: list[str], aspect: str) -> list[dict[str, Any]]:
    column = 2 if aspect == "quality" else 3
    rating: dict[tuple[str, str, str], int] = {}
    for a in kept:
        song, method = items[a[1]]
        rating[(a[0], song, method)] = a[column]
    tests = []
    for m1, m2 in combinations(methods, 2):
        keys = sorted({(p, s) for (p, s, m) in rating if m == m1} & {(p, s) for (p, s, m) in rating if m == m2})
        x = np.array([rating[(p, s, m1)] for p, s in keys], dtype=float)
        y = np.array([rating[(p, s, m2)] for p, s in keys], dtype=float)
        if len(keys) == 0 or np.all(x == y):
            stat, p = None, 1.0
        else:
            result = wilcoxon(x, y)
            stat, p = float(result.statistic), float(result.pvalue)
        tests.append({"a": m1, "b": m2, "pairs": len(keys), "statistic": stat, "p": p,
                      "mean_difference": float((x - y).mean()) if len(keys) else None})
    for test, adjusted in zip(tests, holm([t["p"] for t in tests])):
        test["p_holm"] = adjusted
    return tests


def _demographics(people: list[dict]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {"gender": {}, "age": {}}
    for p in people:
        for key in out:
            value = p[key] or "not given"
            out[key][value] = out[key].get(value, 0) + 1
    return out


def _csv(manifest: dict[str, Any], store: Store, excluded: set[str]) -> str:
    items = item_index(manifest)
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["participant", "song", "method", "item", "quality", "sync", "watched_s", "excluded"])
    for pid, item, quality, sync, watched in store.answers():
        song, method = items[item]
        writer.writerow([_inert(v) for v in (pid, song, method, item, quality, sync, f"{watched:.2f}",
                                             int(pid in excluded))])
    return buf.getvalue()


def _inert(value: Any) -> Any:
    """A CSV cell no spreadsheet runs as a formula: text that begins with ``= + - @``, a tab, a
    carriage return or a line feed gets a leading ``'`` (OWASP's advice); numbers are kept."""
    if isinstance(value, str) and value[:1] in ("=", "+", "-", "@", "\t", "\r", "\n"):
        return "'" + value
    return value


#: Marks with a meaning anywhere in a line of Markdown: the escape itself, code, emphasis, links
#: (with ``[ ]`` escaped, ``( ) !`` start none), table cells, GFM strikethrough, math.
_MD_INLINE = re.compile(r"([\\`*_\[\]|~$])")
#: What starts a heading, a list or a setext underline where a line (or a list item) begins.
_MD_BLOCK_START = re.compile(r"^([#+=-]|\d+(?=[.)]))")
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _md(text: Any) -> str:
    """Text echoed into ``results.md`` (a method name, an id) that reads as itself in any
    Markdown or HTML renderer: ``|`` cannot end a table cell, ``*`` or ``[`` start no markup, a
    leading ``#`` or ``1.`` is no heading or list, ``& < >`` are entities (issue 33: a method
    name's ``<script>`` was kept raw; a renderer passes raw HTML through), control characters
    and line breaks are spaces."""
    escaped = _MD_INLINE.sub(r"\\\1", _CONTROL.sub(" ", str(text)).strip())
    escaped = _MD_BLOCK_START.sub(lambda m: m.group(1) + "\\" if m.group(1).isdigit() else "\\" + m.group(1),
                                  escaped)
    return html.escape(escaped, quote=False)


def _figure(path: Path, summary: dict[str, Any]) -> None:
    """The paper's Fig. 6: each method's share of every Likert score, one panel per aspect. A
    method's name is drawn as text (a ``$`` would start matplotlib's mathtext)."""
    from matplotlib.figure import Figure  # plotting only here

    methods = list(summary["table"])
    fig = Figure(figsize=(8, 1.2 + 0.9 * len(methods)), dpi=120)
    axes = fig.subplots(2, 1, sharex=True)
    colours = ["#b2182b", "#ef8a62", "#d9d9d9", "#67a9cf", "#2166ac"]
    for ax, (aspect, title) in zip(axes, ASPECTS):
        for row, method in enumerate(methods):
            counts = np.array(summary["table"][method][aspect]["counts"], dtype=float)
            shares = counts / counts.sum() if counts.sum() else counts
            left = 0.0
            for k, share in enumerate(shares):
                ax.barh(row, share, left=left, color=colours[k], edgecolor="white",
                        label=str(k + 1) if row == 0 else None)
                left += share
        ax.set_yticks(range(len(methods)), [_CONTROL.sub(" ", m).replace("$", r"\$") for m in methods])
        ax.invert_yaxis()
        ax.set_title(title, fontsize=10)
    axes[-1].set_xlabel("share of ratings")
    axes[0].legend(title="score", ncol=5, fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 1.02))
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")


def _markdown(summary: dict[str, Any]) -> str:
    def cell(v: Any, fmt: str) -> str:
        return "–" if v is None else format(v, fmt)

    lines = ["# Perceptual study results", "",
             f"{summary['included']} of {summary['participants']} responses counted "
             f"({len(summary['excluded'])} excluded, below).", "",
             "| Method | quality mean ± sd | quality ≥ 3 | sync mean ± sd | sync ≥ 3 | ratings |",
             "|---|---:|---:|---:|---:|---:|"]
    for method, row in summary["table"].items():
        q, s = row["quality"], row["sync"]
        lines.append(f"| {_md(method)} | {cell(q['mean'], '.2f')} ± {cell(q['sd'], '.2f')} | "
                     f"{cell(q['share_3_or_more'], '.0%')} | {cell(s['mean'], '.2f')} ± {cell(s['sd'], '.2f')} | "
                     f"{cell(s['share_3_or_more'], '.0%')} | {row['n']} |")
    for aspect, title in ASPECTS:
        lines += ["", f"## Paired tests: {title.lower()} (Wilcoxon signed-rank, Holm-corrected)", "",
                  "| A | B | pairs | mean A − B | p | p (Holm) |", "|---|---|---:|---:|---:|---:|"]
        for t in summary["tests"][aspect]:
            lines.append(f"| {_md(t['a'])} | {_md(t['b'])} | {t['pairs']} | {cell(t['mean_difference'], '+.2f')} | "
                         f"{t['p']:.4f} | {t['p_holm']:.4f} |")
    lines += ["", "## Excluded", ""] + ([f"- {_md(e['participant'])}: {e['reason']}" for e in summary["excluded"]]
                                        or ["- none"])
    lines += ["", "## Demographics (counted responses)", ""]
    for key, counts in summary["demographics"].items():
        lines.append(f"- {key}: " + (", ".join(f"{_md(k)} {v}" for k, v in sorted(counts.items())) or "none"))
    lines += ["", "![response distributions](distributions.png)", ""]
    return "\n".join(lines)
