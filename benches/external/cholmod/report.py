#!/usr/bin/env python3
"""Writes results.md from the raw output of run.sh (standard library only).

Every timing is the median over the rounds (files PROBLEM.CONFIG.R.json with R = 1, 2,
...); the verification runs (R = verify) give the residuals recomputed by
check_solutions.py. Usage: report.py --raw DIR --data DIR --problems p0 pa --out FILE.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from datetime import datetime, timezone
from pathlib import Path

CONFIGS = [
    # name, label
    ("ours-t2", "ours direct-update, 2 threads"),
    ("ours-t1", "ours direct-update, 1 thread"),
    ("cholmod-simplicial-b2", "CHOLMOD simplicial LDL', updown + solve"),
    ("cholmod-updownsolve-b2", "CHOLMOD simplicial LDL', `--updown-solve`"),
    ("cholmod-simplicial-b1", "CHOLMOD simplicial LDL', updown + solve, BLAS 1 thread"),
    ("cholmod-supernodal-b2", "CHOLMOD supernodal LL' → simplicial LDL', updown + solve"),
    ("cholmod-supernodal-b1", "CHOLMOD supernodal LL' → simplicial LDL', BLAS 1 thread"),
    ("cholmod-amd-b2", "CHOLMOD simplicial LDL', AMD ordering"),
    ("cholmod-supernodal-updownsolve-b1", "CHOLMOD supernodal LL' → simplicial LDL', `--updown-solve`, BLAS 1 thread"),
]
SUMMARY = [
    ("cholmod-simplicial-b2", "simplicial, updown + solve"),
    ("cholmod-updownsolve-b2", "simplicial, `--updown-solve`"),
    ("cholmod-supernodal-updownsolve-b1", "supernodal → simplicial, `--updown-solve`, BLAS 1"),
]


def time_v(path: Path) -> dict:
    text = path.read_text()
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", text).group(1)
    parts = [float(x) for x in wall.split(":")]
    seconds = sum(x * 60 ** i for i, x in enumerate(reversed(parts)))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", text).group(1))
    return {"process_s": seconds, "peak_rss_mib": rss / 1024.0}


def load(path: Path) -> float:
    return float(path.read_text().split()[0])  # 1-minute average before the run


def runs(raw: Path, problem: str, config: str) -> list[dict]:
    out = []
    for js in sorted(raw.glob(f"{problem}.{config}.*.json")):
        rep = js.name.split(".")[2]
        if not rep.isdigit():
            continue
        d = json.loads(js.read_text())
        d.update(time_v(js.with_suffix(".time")))
        d["load1"] = load(js.with_suffix(".load"))
        per = d["per_system"]
        d["first_s"] = per[0]["time_s"]
        d["median_later_s"] = statistics.median(r["time_s"] for r in per[1:]) if len(per) > 1 else float("nan")
        d["own_max_residual"] = max(r["rel_residual"] for r in per)
        out.append(d)
    return out


def med(rs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rs)


def fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}" if abs(x) < 1e4 else f"{x:.0f}"


def residual(raw: Path, p: str, name: str, rs: list[dict]) -> str:
    check = raw / f"{p}.{name}.check.json"
    if check.exists():
        return f"{json.loads(check.read_text())['max_rel_residual']:.1e}"
    return f"{max(r['own_max_residual'] for r in rs):.1e} (own)"


def summary(raw: Path, problems: list[str]) -> list[str]:
    """The short table: the main CHOLMOD configurations against ours."""
    out = ["", "## Summary", "",
           "| problem | systems | CHOLMOD configuration | CHOLMOD total | + residual | factor K⁰ | "
           "median later | ours 2 threads | ours 1 thread | ratio 2t (1t) | max residual CHOLMOD / ours | "
           "peak RSS CHOLMOD (after reading) / ours MiB | load |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in problems:
        o2, o1 = runs(raw, p, "ours-t2"), runs(raw, p, "ours-t1")
        if not o2 or not o1:
            continue
        b2, b1 = med(o2, "wall_s"), med(o1, "wall_s")
        for name, label in SUMMARY:
            rs = runs(raw, p, name)
            if not rs:
                continue
            wall = med(rs, "wall_s")
            factor = statistics.median(r["first_analyse_s"] + r["first_factorize_s"] + r["first_convert_s"] for r in rs)
            loads = [r["load1"] for r in rs + o2 + o1]
            out.append(
                f"| {p.upper()} | {rs[0]['systems']} | {label} | {fmt(wall)} s | {fmt(med(rs, 'wall_with_residual_s'))} s | "
                f"{fmt(factor)} s | {1e3 * med(rs, 'median_later_s'):.3g} ms | {fmt(b2)} s ({1e3 * med(o2, 'median_later_s'):.3g} ms) | "
                f"{fmt(b1)} s ({1e3 * med(o1, 'median_later_s'):.3g} ms) | {wall / b2:.2f} ({wall / b1:.2f}) | "
                f"{residual(raw, p, name, rs)} / {residual(raw, p, 'ours-t2', o2)} | "
                f"{med(rs, 'peak_rss_mib'):.0f} ({med(rs, 'rss_after_read_mib'):.0f}) / {med(o2, 'peak_rss_mib'):.0f} | "
                f"{min(loads):.2f}–{max(loads):.2f} |"
            )
    out += ["", "Ours' per-system times include its residual check (one SpMV per system); "
            "CHOLMOD's *total* does not, *+ residual* adds the driver's own check "
            "(`cholmod_sdmult`, single-threaded). *Factor K⁰*: analyse + factorise (+ convert) "
            "of the first matrix. CHOLMOD's peak RSS includes the whole sequence held in memory "
            "(the RSS after reading); krylov-seq reads one system at a time."]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--raw", type=Path, required=True)
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--problems", nargs="+", default=["p0", "pa"])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    raw = args.raw
    lines = ["# CHOLMOD against direct-update: results", ""]
    lines.append(f"Written by `report.py` from the raw output of `run.sh` on "
                 f"{datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}.")
    versions = (raw / "versions.txt").read_text().strip().splitlines() if (raw / "versions.txt").exists() else []
    if versions:
        lines += ["", "Versions and machine: " + "; ".join(versions) + "."]
    lines += [
        "",
        "All times in seconds, medians over the timing rounds (count in the `rounds` column). "
        "*Solve total* is the sum of the per-system solver times (file IO excluded; for "
        "CHOLMOD also the residual check, which krylov-seq's times include: see the "
        "*+ residual* column). *First* is system 0 (analysis + factorisation + solve). "
        "*Median later* is the median time of systems 1, 2, .... *Process* is the whole "
        "process' wall time (`/usr/bin/time -v`, reading the files included), *RSS* its "
        "peak resident set. *Ratio* = solve total / ours' solve total with 2 threads "
        "(1 thread). *Residual*: max ‖f − Ku‖/‖f‖ over all systems recomputed by "
        "`check_solutions.py` from the written solutions (verification run), else "
        "(own) the driver's own. *Load*: 1-minute load average before each round (min–max), "
        "which counts the runs themselves (up to 2 threads each): a load well above 2 on "
        "this 2-core machine means other work ran beside them.",
    ]
    lines += summary(raw, args.problems)
    for p in args.problems:
        base = None
        base1 = None
        rows = []
        for name, label in CONFIGS:
            rs = runs(raw, p, name)
            if not rs:
                continue
            if name == "ours-t2":
                base = med(rs, "wall_s")
            if name == "ours-t1":
                base1 = med(rs, "wall_s")
            rows.append((name, label, rs))
        if not rows:
            continue
        crack = args.data / f"{p}-full.json"
        info = json.loads(crack.read_text()) if crack.exists() else {}
        r0 = rows[0][2][0]
        lines += ["", f"## {p.upper()}: {r0['systems']} systems, n = {r0['n']}", ""]
        if info:
            lines.append(f"Dump: `crack run --problem {p} --solver direct-update --dump-systems` "
                         f"({info.get('steps')} steps, status '{info.get('status')}'); our factor "
                         f"there has {info.get('precond_nnz')} entries.")
            lines.append("")
        lines.append("| solver | rounds | solve total | + residual | first | median later | ratio 2t (1t) | process | residual | RSS MiB | load |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for name, label, rs in rows:
            wall = med(rs, "wall_s")
            with_res = med(rs, "wall_with_residual_s") if "wall_with_residual_s" in rs[0] else None
            resid = residual(raw, p, name, rs)
            ratio = f"{wall / base:.2f} ({wall / base1:.2f})" if base and base1 else "–"
            loads = [r["load1"] for r in rs]
            lines.append(
                f"| {label} | {len(rs)} | {fmt(wall)} | {fmt(with_res) if with_res else 'incl.'} | "
                f"{fmt(med(rs, 'first_s'))} | {1e3 * med(rs, 'median_later_s'):.3g} ms | {ratio} | "
                f"{fmt(med(rs, 'process_s'))} | {resid} | {med(rs, 'peak_rss_mib'):.0f} | "
                f"{min(loads):.2f}–{max(loads):.2f} |"
            )
        # first factorisation and the rest of CHOLMOD's split
        lines += ["", f"CHOLMOD detail ({p.upper()}, medians):", ""]
        lines.append("| configuration | analyse | factorize | convert | nnz(L) analysed → stored | flops | median updown | updown total | solve total | refactors | RSS after reading → peak MiB | BLAS threads / process threads at end |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for name, label, rs in rows:
            if not name.startswith("cholmod"):
                continue
            t = rs[0]["threads"]
            threads = f"{t.get('openblas_get_num_threads', '?')} / {t.get('process_threads_at_end', '?')}"
            lines.append(
                f"| {label} | {fmt(med(rs, 'first_analyse_s'))} | {fmt(med(rs, 'first_factorize_s'))} | "
                f"{fmt(med(rs, 'first_convert_s'))} | {rs[0]['nnz_L']:.4g} → {rs[0]['nnz_L_end']:.4g} | {rs[0]['flops_factor']:.3g} | "
                f"{1e3 * med(rs, 'median_updown_s'):.3g} ms | {fmt(med(rs, 'modify_s'))} | {fmt(med(rs, 'solve_s'))} | "
                f"{rs[0]['refactors']} | {med(rs, 'rss_after_read_mib'):.0f} → {med(rs, 'peak_rss_mib'):.0f} | {threads} |"
            )
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
