"""The tables of docs/planner.md's "Within 0.1 % of the reference: qpso-polish", from
``fleet bench optimality --json``.

``fleet bench optimality --markdown`` prints them after the bench; the bench takes tens of
minutes (hours on a loaded 2-core machine), so its parts can run as separate processes
(``--part``, each with ``--json``) and ``python -m benchmarks.optimality_report RESULT.json
... --out docs/planner.md`` merges saved results, renders them and rewrites only the text
between the block's markers (:data:`BEGIN` and :data:`END` with the name
``planner-optimality``).

Every figure in the block is a key of that result; nothing is computed here but medians and
maxima of its lists (and, for merged parts, the bench's own distributions of the joined
rows: :func:`merge`).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path

NAME = "planner-optimality"
BEGIN = "<!-- generated: {name} (python -m benchmarks.optimality_report; do not edit by hand) -->"
END = "<!-- end generated: {name} -->"
COMMAND = "fleet bench optimality --json"


def _gap(g: float | None) -> str:
    """A gap in percent, signed, with the digits it needs."""
    if g is None:
        return "-"
    return f"{g:+.5f} %" if abs(g) < 0.001 else f"{g:+.3f} %"


def _s(x: float | None) -> str:
    if x is None:
        return "-"
    if abs(x) >= 100:
        return f"{x:,.0f}"
    return f"{x:.1f}" if abs(x) >= 1 else f"{x:.2g}"


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(statistics.median(values)) if values else None


def _worst(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(max(values)) if values else None


def _both(row: dict, key: str) -> tuple[str, str]:
    gaps = row[key]["gap_pct"]
    return _gap(_median(gaps)), _gap(_worst(gaps))


def _cpu(row: dict, key: str) -> str:
    cpu = row[key].get("cpu_seconds")
    return _s(_median(cpu)) if isinstance(cpu, list) else "-"


def _distribution_row(label: str, d: dict | None) -> str:
    if not d:
        return f"| {label} | - | - | - | - |"
    return (f"| {label} | {_gap(d['median_pct'])} | {_gap(d['worst_pct'])} | "
            f"{_gap(d['mean_pct'])} | {d['runs']} |")


def _closed_form(rows: list[dict]) -> list[str]:
    out = ["| case | closed form T (s) | reference | qpso | qpso-polish | grid32 | "
           "wall s: reference / qpso / qpso-polish / grid32 |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['case']} | {r['truth_s']:,.2f} | {_gap(r['reference']['gap_pct'])} | "
                   f"{_gap(_worst(r['qpso']['gap_pct']))} | "
                   f"{_gap(_worst(r['qpso_polish']['gap_pct']))} | "
                   f"{_gap(r['grid32']['gap_pct'])} | {_s(r['reference']['seconds'])} / "
                   f"{_s(r['qpso']['seconds'])} / {_s(r['qpso_polish']['seconds'])} / "
                   f"{_s(r['grid32']['seconds'])} |")
    return out


def _per_field(rows: list[dict], label: str) -> list[str]:
    out = [f"| {label} | reference T (s) | qpso median / worst | qpso-polish median / worst | "
           "CPU s median: qpso / qpso-polish |", "|---|---|---|---|---|"]
    for r in rows:
        q, p = _both(r, "qpso"), _both(r, "qpso_polish")
        out.append(f"| {r.get('field', r.get('vehicle'))} | {r['reference']['time_s']:,.1f} | "
                   f"{q[0]} / {q[1]} | {p[0]} / {p[1]} | {_cpu(r, 'qpso')} / "
                   f"{_cpu(r, 'qpso_polish')} |")
    return out


def optimality_markdown(result: dict) -> str:
    """The block's markdown from one ``fleet bench optimality --json`` result."""
    parts = result.get("parts")
    if parts:
        ran = ", ".join(f"`fleet bench optimality --part {p} --json`" for p in parts)
        lines = [f"Measured with {ran}, merged by `python -m benchmarks.optimality_report` "
                 "(every figure below is a key of those results; gaps are 100 (T / T_truth - "
                 "1)).", ""]
    else:
        lines = [f"Measured with `{COMMAND}` (every figure below is a key of its result; "
                 "gaps are 100 (T / T_truth - 1)).", ""]
    if "closed_form" in result:
        lines += ["**Closed forms** (key `closed_form`; qpso and qpso-polish: generator 0; "
                  "wall seconds):", ""]
        lines += _closed_form(result["closed_form"])
        lines += ["", f"Worst reference gap `closed_form_reference_worst_gap_pct` = "
                  f"{_gap(result['closed_form_reference_worst_gap_pct'])}, worst qpso-polish "
                  f"gap `closed_form_qpso_polish_worst_gap_pct` = "
                  f"{_gap(result['closed_form_qpso_polish_worst_gap_pct'])}.", ""]
    lines += ["**Against the level-set reference, gap distributions** (qpso and qpso-polish "
              "side by side on the same generators; the fields at 1000 x 100, 6 control "
              "points, 1152 samples, the scenarios at their own [planner] settings):", "",
              "| set | median gap | worst gap | mean gap | runs |", "|---|---|---|---|---|"]
    seeds = [r["field"] for r in result.get("redrawn", [])]
    again = f"{len(seeds)} re-drawn fields ({min(seeds)}-{max(seeds)})" if seeds else "re-drawn"
    for label, key in (("seeded fields 0-11: qpso", "qpso_vs_reference"),
                       ("seeded fields 0-11: qpso-polish", "qpso_polish_vs_reference"),
                       ("seeded fields 0-11: grid32", "grid32_vs_reference"),
                       ("seeded fields 0-11: grid8", "grid8_vs_reference"),
                       (f"{again}: qpso", "redrawn_qpso_vs_reference"),
                       (f"{again}: qpso-polish", "redrawn_qpso_polish_vs_reference"),
                       ("2D scenarios: qpso", "scenarios_qpso_vs_reference"),
                       ("2D scenarios: qpso-polish", "scenarios_qpso_polish_vs_reference")):
        if key in result:
            lines.append(_distribution_row(label, result[key]))
    totals = [(label, result.get(f"{prefix}qpso_cpu_seconds_total"),
               result.get(f"{prefix}qpso_polish_cpu_seconds_total"))
              for label, prefix in (("seeded fields", ""), ("re-drawn fields", "redrawn_"),
                                    ("2D scenarios", "scenarios_"))]
    shown = [f"{label} {_s(q)} / {_s(p)}" for label, q, p in totals if q is not None]
    if shown:
        lines += ["", "Total CPU seconds, qpso / qpso-polish (keys `*_cpu_seconds_total`): "
                  + "; ".join(shown) + "."]
    if result.get("fields"):
        lines += ["", "**Per seeded field** (key `fields`; generators 0 and 1):", ""]
        lines += _per_field(result["fields"], "field")
    if result.get("redrawn"):
        lines += ["", "**Per re-drawn field** (key `redrawn`; held out: the settings were "
                  "chosen on fields 0-11):", ""]
        lines += _per_field(result["redrawn"], "field")
    if "table_3_2" in result:
        lines += ["", "**Table 3.2 workload** (key `table_3_2`; its planner streams 0 and 1):",
                  ""]
        lines += _per_field([{"field": "Table 3.2 (7 discs)", **result["table_3_2"]}],
                            "problem")
    if result.get("scenarios"):
        lines += ["", "**Every 2D scenario under scenarios/** (key `scenarios`; each vehicle "
                  "from its start to the scheme's base point, the scenario's own [planner] "
                  "settings and planner stream):", ""]
        lines += _per_field(result["scenarios"], "scenario:vehicle")
    if result.get("qpso_polish_variants"):
        lines += ["", "**qpso-polish's variants** (key `qpso_polish_variants`: Table 3.2 and "
                  "fields 0-11, generators 0 and 1):", "",
                  "| variant | median gap | worst gap | runs over 0.1 % | CPU s in all |",
                  "|---|---|---|---|---|"]
        for v in result["qpso_polish_variants"]:
            lines.append(f"| {v['variant']} | {_gap(v['median_pct'])} | {_gap(v['worst_pct'])} "
                         f"| {v['over_0_1_pct']} of {v['runs']} | {_s(v['cpu_seconds'])} |")
    return "\n".join(lines) + "\n"


#: The row lists of the parts; the other keys are each part's own.
_ROWS = ("closed_form", "fields", "redrawn", "scenarios", "qpso_polish_variants")


def merge(results: list[dict]) -> dict:
    """Results of ``fleet bench optimality --part ...`` as one result: the row lists joined
    in the order given, the re-drawn and scenario distributions and CPU totals recomputed from
    the joined rows (by the bench's own functions); a key two parts both have is an error
    unless it is one of the row lists."""
    from benchmarks.planning import _cpu_totals, _distribution, _gaps
    out: dict = {"benchmark": "optimality", "parts": []}
    for result in results:
        out["parts"] += result.get("parts", ["(all)"])
        for key, value in result.items():
            if key == "parts":
                continue
            if key in _ROWS:
                out[key] = out.get(key, []) + value
            elif key in ("benchmark",):
                continue
            elif key.startswith(("redrawn_", "scenarios_")):
                continue                        # recomputed below from the joined rows
            elif key in out:
                raise ValueError(f"two results both have {key!r}: give each part once")
            else:
                out[key] = value
    for prefix, key in (("redrawn", "redrawn"), ("scenarios", "scenarios")):
        rows = out.get(key)
        if rows:
            out[f"{prefix}_qpso_vs_reference"] = _distribution(_gaps(rows, "qpso"))
            out[f"{prefix}_qpso_polish_vs_reference"] = _distribution(_gaps(rows, "qpso_polish"))
            out.update(_cpu_totals(rows, f"{prefix}_"))
    return out


def replace_block(text: str, body: str, name: str = NAME) -> str:
    """``text`` with the lines between the block's markers replaced by ``body``; a document
    without them is an error."""
    begin, end = BEGIN.format(name=name), END.format(name=name)
    pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise ValueError(f"no block {name!r}: expected the line {begin!r} and later {end!r}")
    return pattern.sub(lambda _: f"{begin}\n{body.rstrip()}\n{end}", text, count=1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("result", nargs="+", help=f"saved results of `{COMMAND}` (several: "
                   "its --part results, merged)")
    p.add_argument("--out", metavar="FILE", help="the document whose block to rewrite "
                   "(default: print the markdown)")
    args = p.parse_args(argv)
    results = [json.loads(Path(r).read_text()) for r in args.result]
    body = optimality_markdown(results[0] if len(results) == 1 else merge(results))
    if not args.out:
        sys.stdout.write(body)
        return 0
    doc = Path(args.out)
    text = doc.read_text()
    new = replace_block(text, body)
    if new != text:
        doc.write_text(new)
        print(f"wrote {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
