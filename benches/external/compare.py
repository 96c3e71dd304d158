#!/usr/bin/env python3
"""Our sequence solvers against scipy / pyamg anchors on the same dumped sequences.

1. `crack run --dump-systems` writes P0 to failure and the first 50 systems of PA.
2. Ours: `krylov-seq` with pcg, srks-explicit (both IC(xi = 1e-5), the driver's default),
   direct and direct-update, each under `/usr/bin/time -v` for its peak memory, with
   `--solutions` so that check_solutions.py recomputes every residual independently.
3. Theirs: replay.py with superlu, cg-factor-once and pyamg, each in its own process.
4. Writes results.md: one table per problem, the exact commands, date and machine.

Runs go one after the other, each single-threaded (krylov-seq's default --threads 1; BLAS
threads pinned to 1 for Python). Raw JSON outputs are kept in DATA/raw/.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
RELEASE = REPO / "target" / "release"
BIN: Path = RELEASE  # set by main() to a snapshot of the release binaries
PYTHON = HERE / ".venv" / "bin" / "python"
TOL = 1e-8
DRIVER_XI = "1e-5"  # crack-driver's DEFAULT_XI; krylov-seq's own default is 1e-3
OURS = ("pcg", "srks-explicit", "direct", "direct-update")
THEIRS = ("superlu", "cg-factor-once", "pyamg")
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@dataclass
class Problem:
    name: str
    dump_steps: int | None  # None: to failure
    systems: int | None  # systems replayed by every solver (None: all dumped)
    amg_systems: int | None  # pyamg replays only this many (None: as `systems`)
    runs: list[dict] = field(default_factory=list)


@dataclass
class Log:
    commands: list[str] = field(default_factory=list)

    def run(self, argv: list, stdout_path: Path | None = None) -> subprocess.CompletedProcess:
        argv = [str(a) for a in argv]
        shown = " ".join(shlex.quote(a.replace(str(REPO) + "/", "")) for a in argv)
        self.commands.append(shown)
        print(f"$ {shown}", flush=True)
        done = subprocess.run(argv, cwd=REPO, env=ENV, capture_output=True, text=True)
        if stdout_path is not None:
            stdout_path.write_text(done.stdout)
        return done


def dump(problem: Problem, data: Path, log: Log) -> Path:
    """Dumps the problem's sequence with direct-update (the fastest driver run)."""
    out = data / problem.name
    if out.exists():
        shutil.rmtree(out)
    argv = [BIN / "crack", "run", "--problem", problem.name, "--solver", "direct-update",
            "--dump-systems", out, "--quiet", "--json", "--out", data / f"{problem.name}.h5"]
    if problem.dump_steps is not None:
        argv += ["--max-steps", problem.dump_steps]
    done = log.run(argv)
    if done.returncode != 0:
        raise RuntimeError(f"dump of {problem.name} failed:\n{done.stderr}")
    return out


def first_systems(directory: Path, count: int) -> Path:
    """A directory of symlinks to the first `count` systems, for krylov-seq (no such flag)."""
    sub = directory.parent / f"{directory.name}-first{count}"
    if sub.exists():
        shutil.rmtree(sub)
    sub.mkdir()
    for k in range(count):
        names = [f"f_{k:04d}.mtx", "K_0000.mtx" if k == 0 else f"dK_{k:04d}.mtx"]
        for name in names:
            if not (directory / name).exists():
                raise RuntimeError(f"{directory} holds fewer than {count} systems")
            (sub / name).symlink_to(directory / name)
    return sub


def run_ours(solver: str, directory: Path, raw: Path, log: Log) -> dict:
    load = os.getloadavg()[0]
    solutions = raw / f"solutions-{solver}"
    timing = raw / f"time-{solver}.txt"
    argv = ["/usr/bin/time", "-v", "-o", timing, BIN / "krylov-seq", "--dir", directory,
            "--solver", solver, "--json", "--solutions", solutions]
    if solver in ("pcg", "srks-explicit"):
        argv += ["--xi", DRIVER_XI]
    done = log.run(argv)
    if done.returncode != 0:
        return {"solver": solver, "failed": done.stderr.strip().splitlines()[-1:]}
    result = json.loads(done.stdout)
    rss_kib = re.search(r"Maximum resident set size \(kbytes\): (\d+)", timing.read_text())
    result["peak_rss_mib"] = int(rss_kib.group(1)) / 1024.0
    check = log.run([PYTHON, HERE / "check_solutions.py", directory, solutions, "--json"])
    if check.returncode != 0:
        raise RuntimeError(f"check_solutions failed:\n{check.stderr}")
    recomputed = json.loads(check.stdout)["rel_residuals"]
    for row, r in zip(result["per_system"], recomputed, strict=True):
        row["reported_rel_residual"], row["rel_residual"] = row["rel_residual"], r
    shutil.rmtree(solutions)
    result["ours"] = True
    result["load_before"] = load
    return result


def run_theirs(method: str, directory: Path, systems: int | None, log: Log) -> dict:
    load = os.getloadavg()[0]
    argv = [PYTHON, HERE / "replay.py", directory, "--method", method, "--tol", TOL, "--json"]
    if systems is not None:
        argv += ["--max-systems", systems]
    done = log.run(argv)
    if done.returncode != 0:
        return {"solver": method, "failed": done.stderr.strip().splitlines()[-1:]}
    return {**json.loads(done.stdout), "load_before": load}


def snapshot_binaries(data: Path) -> tuple[Path, dict]:
    """Copies crack and krylov-seq out of target/ (others may rebuild them meanwhile)."""
    out = data / "bin"
    out.mkdir(parents=True, exist_ok=True)
    described = {}
    for name in ("crack", "krylov-seq"):
        shutil.copy2(RELEASE / name, out / name)
        digest = hashlib.sha256((out / name).read_bytes()).hexdigest()[:12]
        version = subprocess.run([out / name, "--version"], capture_output=True, text=True).stdout.strip()
        described[name] = f"{version}, sha256 {digest}…"
    return out, described


def machine() -> dict:
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = re.search(r"Model name:\s*(.+)", lscpu)
    mem_kib = int(re.search(r"MemTotal:\s+(\d+)", Path("/proc/meminfo").read_text()).group(1))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
    versions = subprocess.run([PYTHON, "-c", "import numpy, scipy, pyamg, sys; "
                               "print(sys.version.split()[0], numpy.__version__, scipy.__version__, pyamg.__version__)"],
                              capture_output=True, text=True).stdout.split()
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "nproc": len(os.sched_getaffinity(0)),  # what `nproc` prints
        "model": model.group(1).strip() if model else "unknown",
        "memory_gib": mem_kib / 2**20,
        "kernel": platform.release(),
        "commit": commit.stdout.strip(),
        "versions": dict(zip(("python", "numpy", "scipy", "pyamg"), versions, strict=False)),
    }


# ------------------------------------------------------------------------------ reporting


def fmt(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}f}"


def residual_status(run: dict) -> str:
    rows = run["per_system"]
    above = [k for k, r in enumerate(rows) if not r["rel_residual"] <= TOL]
    unconverged = [k for k, r in enumerate(rows) if not r.get("converged", True)]
    if not above and not unconverged:
        return "yes"
    parts = []
    if above:
        parts.append(f"**NO**: {len(above)} above 1e-8 (systems {', '.join(map(str, above[:5]))}{'…' if len(above) > 5 else ''})")
    if unconverged:
        parts.append(f"**CG did not converge** on {len(unconverged)} (systems {', '.join(map(str, unconverged[:5]))})")
    return "; ".join(parts)


def table(problem: Problem) -> str:
    runs = {r["solver"]: r for r in problem.runs}
    reference = runs.get("direct-update")
    head = ("| solver | side | systems | total iterations | wall (s) | setup (s) | system 0 (s) "
            "| mean of systems 1.. (s) | max ‖f−Ku‖/‖f‖ | ≤ 1e-8 on every system | peak RSS (MiB) "
            "| wall / direct-update | RSS / direct-update | load before |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in problem.runs:
        side = "ours" if r.get("ours") else "scipy/pyamg"
        if "failed" in r:
            lines.append(f"| {r['solver']} | {side} | failed: {' '.join(r['failed'])} |" + " |" * 11)
            continue
        rows = r["per_system"]
        m = len(rows)
        later = [x["time_s"] for x in rows[1:]]
        setup = fmt(r["setup_s"], 3) if "setup_s" in r else "–¹"
        if reference and "failed" not in reference:
            ref_wall = sum(x["time_s"] for x in reference["per_system"][:m])
            time_ratio = fmt(r["wall_s"] / ref_wall, 1)
            rss_ratio = fmt(r["peak_rss_mib"] / reference["peak_rss_mib"], 1)
        else:
            time_ratio = rss_ratio = "–"
        max_res = max(x["rel_residual"] for x in rows)
        lines.append(
            f"| {r['solver']} | {side} | {m} | {r['total_iterations']} | {fmt(r['wall_s'])} | {setup} "
            f"| {fmt(rows[0]['time_s'], 3)} | {fmt(sum(later) / len(later), 4) if later else '–'} "
            f"| {max_res:.2e} | {residual_status(r)} | {r['peak_rss_mib']:.0f} | {time_ratio} | {rss_ratio} "
            f"| {r['load_before']:.1f} |"
        )
    return "\n".join(lines)


def write_report(path: Path, problems: list[Problem], info: dict, log: Log) -> None:
    v = info["versions"]
    out = [
        "# External anchors: our sequence solvers against scipy and pyamg",
        "",
        "Generated by `bash benches/external/run.sh` (`compare.py`); see `README.md` beside this "
        "file for what each method does.",
        "",
        f"- Date: {info['date']}; repository commit {info['commit']} (working tree as it was then).",
        f"- Machine: {info['model']}, `nproc` = {info['nproc']}, {info['memory_gib']:.0f} GiB, "
        f"Linux {info['kernel']}; shared with other work, runs one at a time, one thread each.",
        "- Binaries (copied from target/release at the start): "
        + "; ".join(f"`{k}` {d}" for k, d in info["binaries"].items()) + ".",
        f"- Python {v.get('python')}, numpy {v.get('numpy')}, scipy {v.get('scipy')}, pyamg {v.get('pyamg')}.",
        f"- Tolerance 1e-8 for every iterative method; ours with IC(ξ = {DRIVER_XI}) (the driver's default), "
        "δ = 1e-7, zero initial guess; theirs (CG) zero initial guess too.",
        "",
        "Columns: *wall* is the sum over systems of the solver's own time, file reading and the "
        "accumulation of dK into K excluded (as krylov-seq counts it); system 0 includes the one-off "
        "setup (factorisation, IC(ξ), AMG hierarchy). *setup* is that one-off part where the tool "
        "reports it. *load before* is the 1-minute load average when the run started (2 cores; "
        "other people's builds and benchmarks share the machine, so wall times measured under a "
        "load above 2 are inflated). *max ‖f−Ku‖/‖f‖* is recomputed with numpy from the returned solutions for "
        "every method (for ours from `krylov-seq --solutions`, checked by `check_solutions.py`). "
        "*peak RSS* is the whole process's maximum resident set size: `/usr/bin/time -v` for "
        "krylov-seq, `getrusage` inside replay.py for Python (interpreter, numpy, scipy and pyamg "
        "included). Ratios are to our direct-update over the same first systems.",
        "",
        "¹ `krylov-seq --json` does not split setup from system 0's time.",
        "",
    ]
    for p in (p for p in problems if p.runs):
        counts = {r["solver"]: len(r.get("per_system", [])) for r in p.runs}
        out += [f"## {p.name.upper()}", "", table(p), ""]
        n = next((r["n"] for r in p.runs if "n" in r), "?")
        out += [f"n = {n} free dofs; systems replayed: {sorted(set(counts.values()))}.", ""]
        for r in p.runs:
            if r.get("info"):
                out.append(f"- {r['solver']}: {json.dumps(r['info'])}")
        out.append("")
    out += ["## Commands", "", "```sh", *log.commands, "```", ""]
    path.write_text("\n".join(out))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=HERE / "data", help="scratch directory (default benches/external/data)")
    parser.add_argument("--pa-systems", type=int, default=10,
                        help="PA systems (of the 50 dumped) replayed by every solver (default 10: PCG alone "
                             "needs about 1 min per PA system)")
    parser.add_argument("--pa-amg-systems", type=int, default=1,
                        help="PA systems replayed by pyamg (default 1: about 5.5 min per PA system)")
    parser.add_argument("--out", type=Path, default=HERE / "results.md")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: rewrite --out from the raw JSON of the last run in DATA/raw")
    args = parser.parse_args()
    problems = [
        Problem("p0", dump_steps=None, systems=None, amg_systems=None),
        Problem("pa", dump_steps=50, systems=args.pa_systems, amg_systems=args.pa_amg_systems),
    ]
    if args.report_only:
        meta = json.loads((args.data / "raw" / "meta.json").read_text())
        for p in problems:
            for solver in OURS + THEIRS:
                path = args.data / "raw" / p.name / f"{solver}.json"
                if path.exists():
                    p.runs.append(json.loads(path.read_text()))
        log = Log(meta["commands"])
        write_report(args.out, problems, meta["info"], log)
        print(f"wrote {args.out}")
        return 0
    for tool in (RELEASE / "crack", RELEASE / "krylov-seq", PYTHON, Path("/usr/bin/time")):
        if not tool.exists():
            sys.exit(f"missing {tool} (run benches/external/run.sh, which builds and installs what is missing)")
    args.data.mkdir(parents=True, exist_ok=True)
    global BIN
    BIN, binaries = snapshot_binaries(args.data)
    log = Log()
    info = {**machine(), "binaries": binaries}
    for p in problems:
        directory = dump(p, args.data, log)
        if p.systems is not None and p.systems < (p.dump_steps or 0):
            directory = first_systems(directory, p.systems)
            log.commands.append(f"# {directory.name}: symlinks to the first {p.systems} systems of {p.name} "
                                "(krylov-seq reads a directory to its end)")
        raw = args.data / "raw" / p.name
        raw.mkdir(parents=True, exist_ok=True)
        for solver in OURS:
            p.runs.append(run_ours(solver, directory, raw, log))
        for method in THEIRS:
            count = p.amg_systems if method == "pyamg" and p.amg_systems is not None else p.systems
            p.runs.append(run_theirs(method, directory, count, log))
        for r in p.runs:
            (raw / f"{r['solver']}.json").write_text(json.dumps(r))
        (args.data / "raw" / "meta.json").write_text(json.dumps({"info": info, "commands": log.commands}))
        write_report(args.out, problems, info, log)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
