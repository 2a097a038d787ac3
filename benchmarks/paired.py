"""Two models scored on the same frames, compared instance by instance (issue 18's rules).

A difference of a point or two in a mean rate is within the noise of a few hundred
instances; the instances where exactly one of the two models is right say more. For each
criterion this reads two ``bislim6d eval --json`` reports of the same instances and
counts the instances only A gets right and those only B gets right, with the exact sign
test on them (the binomial distribution with p = 1/2): the one-sided p of B winning at
least that many, and the two-sided p. Rates are the reports' own means over the objects.
Writes ``benchmarks/results/NAME.{md,json}`` (default paired).

Usage: python benchmarks/paired.py A.json B.json [--name NAME] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from math import comb
from pathlib import Path

from _common import REPO, add_results_option, write_results

from bislim6d.runtime.evaluation import CRITERIA


def sign_test(wins: int, losses: int) -> tuple[float, float]:
    """One-sided p of at least ``wins`` successes in ``wins + losses`` fair coin flips,
    and the two-sided p (the chance of a split at least as uneven either way)."""
    n = wins + losses
    if n == 0:
        return 1.0, 1.0

    def tail(k: int) -> float:
        return sum(comb(n, i) for i in range(k, n + 1)) / 2**n

    return tail(wins), min(1.0, 2 * tail(max(wins, losses)))


def instances(report: dict, path: Path) -> dict[tuple, dict[str, bool]]:
    """(scene_id, im_id, obj_id, inst) -> {criterion: correct} of one eval report."""
    try:
        rows = report["instances"]
        return {(r["scene_id"], r["im_id"], r["obj_id"], r["inst"]): r["correct"] for r in rows}
    except (KeyError, TypeError):
        raise SystemExit(f"{path}: not a `bislim6d eval --json` report") from None


def compare(a: dict, b: dict, a_path: Path, b_path: Path) -> list[dict]:
    """One row per criterion: both reports' mean rates (percent) and the discordant
    instances with their sign-test p values."""
    a_rows, b_rows = instances(a, a_path), instances(b, b_path)
    if a_rows.keys() != b_rows.keys():
        raise SystemExit(
            f"{a_path} and {b_path} score different instances "
            f"({len(a_rows)} and {len(b_rows)}; {len(a_rows.keys() ^ b_rows.keys())} in one only)"
        )
    rows = []
    for criterion in CRITERIA:
        only_a = sum(a_rows[k][criterion] and not b_rows[k][criterion] for k in a_rows)
        only_b = sum(b_rows[k][criterion] and not a_rows[k][criterion] for k in a_rows)
        one_sided, two_sided = sign_test(only_b, only_a)
        rows.append({
            "criterion": criterion,
            "a": 100 * a["mean"][criterion],
            "b": 100 * b["mean"][criterion],
            "only_a": only_a,
            "only_b": only_b,
            "p_b_better": one_sided,
            "p_two_sided": two_sided,
        })  # fmt: skip
    return rows


def report_lines(rows: list[dict], a_path: Path, b_path: Path, count: int) -> list[str]:
    """The markdown of NAME.md."""
    a_name, b_name = (os.path.relpath(p.resolve(), REPO) for p in (a_path, b_path))
    lines = [
        "# Paired comparison of two evaluations",
        "",
        f"`python benchmarks/paired.py {a_name} {b_name}`: A = `{a_name}`, B = `{b_name}`, "
        f"{count} instances. Rates: each report's mean over the objects, percent; only A / "
        "only B: the instances that one of them alone gets right; p: the exact sign test "
        "on those (one-sided: of B winning at least that many; two-sided).",
        "",
        "| criterion | A | B | B - A | only A | only B | p (B better) | p (two-sided) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['criterion']} | {r['a']:.1f} | {r['b']:.1f} | {r['b'] - r['a']:+.1f} | "
            f"{r['only_a']} | {r['only_b']} | {r['p_b_better']:.3f} | {r['p_two_sided']:.3f} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path, help="the reference's eval JSON")
    parser.add_argument("b", type=Path, help="the candidate's eval JSON")
    parser.add_argument("--name", default="paired")
    add_results_option(parser)
    args = parser.parse_args()
    reports = []
    for path in (args.a, args.b):
        try:
            reports.append(json.loads(path.read_text()))
        except (OSError, ValueError) as exc:
            raise SystemExit(f"{path}: cannot read an eval report ({exc})") from None
    rows = compare(*reports, args.a, args.b)
    count = len(reports[0]["instances"])
    data = {"a": str(args.a), "b": str(args.b), "instances": count, "rows": rows}
    write_results(args.name, data, report_lines(rows, args.a, args.b, count), args.out)


if __name__ == "__main__":
    main()
