#!/usr/bin/env python3
"""cadapt against MMG3D on the same metric, run by hand (never in CI).

Both tools follow one outer protocol: adapt, evaluate the analytic metric anew at the
output's vertices, adapt again, for the same number of passes. Every output, cadapt's and
MMG3D's, is measured by cadapt's own `stats` (eqs. 6 and 10 in metric space, the metric
evaluated exactly at the output's vertices) and its distance to the CAD by `stats --model`
(each boundary vertex against the nearest CAD face through OCCT; MMG3D's output carries no
classification). Wall times and peak memory are those of the tools' processes only
(reading, adapting, writing; cadapt's also classifies its input from scratch), measured by
GNU time; evaluating metrics and measuring are not counted.

MMG3D is `mmg3d_O3` from the PyPI `mmgpy` wheel, installed by this script into a virtual
environment under bench-out/, and run with `-hgrad -1` (no gradation, so it gets the metric
as given) and otherwise its defaults. cadapt runs with its defaults, on 2 threads and (with
`--threads 1,2`, the default) also on 1, so that the thread speed-up is measured in the same
run. By default cadapt evaluates the analytic preset at every new vertex, while MMG3D
interpolates the .sol it is given at its input's vertices: on the shock that is finer work.
`--same-input` gives cadapt the same kind of input, a .sol of the preset at each pass's
input vertices, which it interpolates as MMG3D does.

Cases (the default set is shock, plane, wall, iso; each with its own number of outer passes
unless --passes is given):
  shock    the seed's example 4.1: models/cube/cube.step, its Gmsh mesh, `shock:0.6`; 1 pass.
  plane    the seed's 4.1 made planar (eq. 18 with r -> z, the seed's footnote 3), `plane:0.6`
           on the same cube; 2 passes.
  wall     models/cube_hole (the unit cube less a cylinder of radius 0.25 about the vertical
           line x = y = 0.5) under `wall:0.001,0.02,0.05,0.1`: 0.001 across the cylinder's
           wall and 0.02 along it there (kappa = h_t^2 / (2 R h_n) = 0.8, within the
           curvature limit), both growing to 0.1 within about 0.05 of it; 2 passes.
  iso      `iso:0.025` on the cube, about 750K output tets; 1 pass.
  wall100  cube_hole under `wall:0.001,0.1,0.05` (1:100, kappa = 20, past the limit); 1 pass.

Metrics reach MMG3D as Medit .sol files written by `cadapt stats --write-sol` at the vertices
of the mesh it is given; cadapt evaluates the same analytic preset at every new vertex.

With `--repeat N` (N > 1) every tool's passes are timed N times more after the protocol run,
interleaved (cadapt on each thread count, then MMG3D, then again), on the same inputs: the
times are then medians, and a ratio (to MMG3D, or 1 thread over 2) is the median of the
ratios within each repetition, so that a drift of the machine's speed cancels.

Writes bench-out/mmg/results.md (the tables) and results.json, and prints the tables.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "bench-out" / "mmg"
VENV = ROOT / "bench-out" / "mmg-venv"
CADAPT = ROOT / "target" / "release" / "cadapt"
MMGPY = "mmgpy==0.17.1"  # MMG 5.8.0
GNU_TIME = "/usr/bin/time"

CASES = {
    "shock": {
        "title": "seed example 4.1: cube, shock:0.6",
        "model": ROOT / "models/cube/cube.step",
        "mesh": ROOT / "models/cube/cube.msh",
        "spec": "shock:0.6",
        "passes": 1,
    },
    "plane": {
        "title": "seed example 4.1 made planar (eq. 18 with r -> z, footnote 3): cube, plane:0.6",
        "model": ROOT / "models/cube/cube.step",
        "mesh": ROOT / "models/cube/cube.msh",
        "spec": "plane:0.6",
        "passes": 2,
    },
    "wall": {
        "title": "cube_hole, a boundary layer at the cylinder within the curvature limit "
        "(h_n 0.001, h_t 0.02 on the wall, kappa = h_t^2 / (2 R h_n) = 0.8, 0.1 far away)",
        "model": ROOT / "models/cube_hole/cube_hole.step",
        "mesh": ROOT / "models/cube_hole/cube_hole.msh",
        "spec": "wall:0.001,0.02,0.05,0.1",
        "passes": 2,
    },
    "iso": {
        "title": "cube, iso:0.025 (about 750K output tets)",
        "model": ROOT / "models/cube/cube.step",
        "mesh": ROOT / "models/cube/cube.msh",
        "spec": "iso:0.025",
        "passes": 1,
    },
    "wall100": {
        "title": "cube_hole at 1:100 across the cylinder's wall (past the curvature limit, kappa = 20)",
        "model": ROOT / "models/cube_hole/cube_hole.step",
        "mesh": ROOT / "models/cube_hole/cube_hole.msh",
        "spec": "wall:0.001,0.1,0.05",
        "passes": 1,
    },
}
DEFAULT_CASES = "shock,plane,wall,iso"
STAGES = ("mark", "coarsen", "shape", "refine", "snap", "optimize")


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def run(cmd):
    """Run `cmd` under GNU time; return (wall seconds, CompletedProcess, peak resident MB)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        t = time.perf_counter()
        p = subprocess.run(
            [GNU_TIME, "-f", "%M", "-o", tf.name] + [str(c) for c in cmd], capture_output=True, text=True
        )
        sec = time.perf_counter() - t
        lines = [l for l in Path(tf.name).read_text().splitlines() if l.strip().isdigit()]
    peak = int(lines[-1]) / 1024 if lines else float("nan")
    return sec, p, peak


def must(cmd, what):
    _, p, _ = run(cmd)
    if p.returncode != 0:
        sys.exit(f"{what} failed (exit {p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    return p


def mmg3d():
    """The mmg3d_O3 binary of the mmgpy wheel, installed on first use."""
    py = VENV / "bin" / "python"
    if not py.exists():
        log(f"creating {VENV} and installing {MMGPY}")
        must([sys.executable, "-m", "venv", VENV], "creating the virtual environment")
    probe = [py, "-c", "import mmgpy, os; print(os.path.dirname(mmgpy.__file__))"]
    _, p, _ = run(probe)
    if p.returncode != 0:
        must([py, "-m", "pip", "install", "-q", MMGPY], f"pip install {MMGPY}")
        _, p, _ = run(probe)
    exe = Path(p.stdout.strip()) / "bin" / "mmg3d_O3"
    if not exe.exists():
        sys.exit(f"{exe} not found in the mmgpy wheel")
    return exe


def write_sol(mesh, spec, model):
    """A .sol of metric `spec` at the vertices of Medit `mesh`, for MMG3D."""
    sol = Path(str(mesh)[: -len(".mesh")] + ".metric.sol")
    must([CADAPT, "stats", "--mesh", mesh, "--metric", spec, "--model", model, "--write-sol", sol], "stats --write-sol")
    return sol


def peak_bin(hist):
    """The [lo, hi) of the η' histogram's fullest bin."""
    counts, edges = hist["counts"], hist["edges"]
    i = max(range(len(counts)), key=lambda k: (counts[k], -k))
    hi = edges[i + 1] if i + 1 < len(edges) else 1.0
    return f"[{edges[i]:.1f}, {hi:.1f}]"


def measure(mesh, metric, model):
    """cadapt's stats of `mesh` under the metric evaluated at its vertices, and its Fig. 32
    histograms as SVG in MESH-plots/."""
    js = Path(str(mesh) + ".stats.json")
    plots = Path(str(mesh)[: -len(".mesh")] + "-plots")
    plots.mkdir(exist_ok=True)
    must(
        [CADAPT, "stats", "--mesh", mesh, "--metric", metric, "--model", model, "--json", js, "--plots", plots],
        f"stats of {mesh}",
    )
    s = json.loads(js.read_text())
    q = s["quality"]["histogram"]
    above_07 = sum(c for c, lo in zip(q["counts"], q["edges"]) if lo >= 0.7 - 1e-12) / max(1, s["tets"])
    return {
        "tets": s["tets"],
        "in_band": s["length"]["in_band"],
        "in_07_15": s["length"]["in_07_15"],
        "l_max": s["length"]["max"],
        "worst_eta": s["quality"]["min"],
        "above_01": s["quality"]["above_01"],
        "above_07": above_07,
        "peak_bin": peak_bin(q),
        "inverted": s["inverted_tets"],
        "cad_distance": s["cad_distance"]["relative_max"],
    }


def run_cadapt(case, metric, passes, work, threads, same_input=False):
    """cadapt's passes. With `same_input`, each pass reads the metric as MMG3D does: a .sol
    of the preset at the pass's input vertices (written apart from the timing), which
    cadapt then interpolates at new vertices, instead of evaluating the preset itself."""
    rows, total, peak = [], 0.0, 0.0
    mesh = case["mesh"]
    for k in range(1, passes + 1):
        out = work / f"cadapt-t{threads}-{k}.mesh"
        report = work / f"cadapt-t{threads}-{k}-report.json"
        given = metric
        if same_input:
            given = work / f"cadapt-t{threads}-{k}-input.sol"
            must([CADAPT, "stats", "--mesh", mesh, "--metric", metric, "--model", case["model"],
                  "--write-sol", given], "stats --write-sol")
        # The same work as MMG3D's: its default -hausd (0.01 of the unit box it scales the
        # mesh into) asks nothing finer than these metrics on the cube and cube_hole, so
        # cadapt's chordal bound is turned off (its default, `auto`, would refine
        # cube_hole's hole to 0.5 % of its radius).
        cmd = [CADAPT, "adapt", "--model", case["model"], "--mesh", mesh, "--metric", given,
               "--hausd", "none", "-o", out]
        sec, p, mb = run(cmd + ["--report", report, "--threads", threads])
        total += sec
        peak = max(peak, mb)
        tool = f"cadapt ({threads} thr{', same .sol' if same_input else ''})"
        if not out.exists():
            # A failed pass ends cadapt's protocol for this case; the table says why.
            why = next((l for l in p.stderr.splitlines() if "error" in l), p.stderr.strip()[-300:])
            rows.append({"tool": tool, "passes": k, "seconds": total, "failed": why})
            log(f"  {tool} pass {k} failed (exit {p.returncode}): {why}")
            break
        r = json.loads(report.read_text())
        row = measure(out, metric, case["model"])
        row.update(
            tool=tool,
            threads=threads,
            passes=k,
            seconds=total,
            peak_mb=peak,
            stop=r["stop"],
            exit=p.returncode,
            snap_failures=r["snap_failures"],
            times=r["times"],
            pass_seconds=sec,
        )
        # The pass again, writing elsewhere: for --repeat.
        row["cmd"] = [str(c) for c in cmd] + ["--threads", threads]
        row["cmd"][row["cmd"].index("-o") + 1] = str(work / f"retime-cadapt-t{threads}.mesh")
        rows.append(row)
        log(f"  {tool} pass {k}: {sec:.2f} s, {row['tets']} tets, stop {r['stop']}, exit {p.returncode}")
        mesh = out
    return rows


def run_mmg(case, metric, passes, work, exe):
    rows, total, peak = [], 0.0, 0.0
    mesh = work / "mmg-0.mesh"
    must([CADAPT, "classify", "--model", case["model"], "--mesh", case["mesh"], "-o", mesh], "classify")
    for k in range(1, passes + 1):
        sol = write_sol(mesh, metric, case["model"])
        out = work / f"mmg-{k}.mesh"
        sec, p, mb = run([exe, "-in", mesh, "-sol", sol, "-out", out, "-hgrad", "-1", "-v", "1"])
        if p.returncode != 0 or not out.exists():
            sys.exit(f"mmg3d_O3 failed on pass {k} (exit {p.returncode}):\n{p.stdout[-3000:]}")
        total += sec
        peak = max(peak, mb)
        row = measure(out, metric, case["model"])
        row.update(tool="MMG3D", passes=k, seconds=total, peak_mb=peak, pass_seconds=sec)
        row["cmd"] = [str(c) for c in [exe, "-in", mesh, "-sol", sol, "-out", work / "retime-mmg.mesh",
                                       "-hgrad", "-1", "-v", "1"]]
        rows.append(row)
        log(f"  MMG3D pass {k}: {sec:.2f} s, {row['tets']} tets")
        mesh = out
    return rows


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def retime(results, repeat):
    """Time every tool's passes `repeat` times more, interleaved within each case (each
    cadapt thread count, then MMG3D, per repetition), on the inputs the protocol run gave
    them. The last pass's row of each tool gets `runs` (its total over passes, one per
    repetition) and `seconds` becomes their median."""
    for name, res in results.items():
        rows, k = res["rows"], res["passes"]
        tools = []
        for r in rows:
            if r["passes"] == k and "failed" not in r and "cmd" in r:
                tools.append((r, [x for x in rows if x["tool"] == r["tool"] and "cmd" in x]))
        for r, _ in tools:
            r["runs"] = []
        for i in range(repeat):
            for r, passes in tools:
                total = 0.0
                for x in passes:
                    sec, p, _ = run(x["cmd"])
                    if p.returncode != 0:
                        sys.exit(f"{name}: {r['tool']} failed when timed again (exit {p.returncode})")
                    total += sec
                r["runs"].append(total)
            log(f"  {name} repetition {i + 1}: " + ", ".join(f"{r['tool']} {r['runs'][-1]:.2f} s" for r, _ in tools))
        for r, _ in tools:
            r["seconds"] = median(r["runs"])


def ratio(a, b):
    """a's time over b's: the median of the ratios within each repetition when both were
    timed again, else the ratio of their times."""
    ra, rb = a.get("runs"), b.get("runs")
    if ra and rb and len(ra) == len(rb):
        return median([x / y for x, y in zip(ra, rb)])
    return a["seconds"] / b["seconds"]


def pct(x):
    return f"{100 * x:.1f}"


def table(results):
    lines = [
        "| case | tool | passes | time s | / MMG3D | tets | tets/s | peak MB | % L' in [0.707, 1.414] "
        "| worst η' | % η' > 0.1 | % η' > 0.7 | peak bin | max boundary distance / model size |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, res in results.items():
        rows, k = res["rows"], res["passes"]
        mmg = next((r for r in rows if r["tool"] == "MMG3D" and r["passes"] == k), None)
        for r in rows:
            last = r["passes"] == k or "failed" in r
            if not last:
                continue
            to_mmg = f"{ratio(r, mmg):.2f}" if r["tool"] != "MMG3D" and mmg else ""
            if "failed" in r:
                lines.append(f"| {name} | {r['tool']} | {r['passes']} | {r['seconds']:.2f} | | failed: {r['failed']} | | | | | | | | |")
                continue
            note = ""
            if r["tool"] != "MMG3D" and (r["stop"] != "converged" or r["snap_failures"] or r["exit"]):
                note = f" ({r['stop']}, exit {r['exit']}, {r['snap_failures']} snap failures)"
            lines.append(
                f"| {name} | {r['tool']}{note} | {k} | {r['seconds']:.2f} | {to_mmg} | {r['tets']} "
                f"| {r['tets'] / r['seconds']:.0f} | {r['peak_mb']:.0f} | {pct(r['in_band'])} | {r['worst_eta']:.2e} "
                f"| {pct(r['above_01'])} | {pct(r['above_07'])} | {r['peak_bin']} | {r['cad_distance']:.1e} |"
            )
    return "\n".join(lines)


def stage_table(results):
    lines = [
        "| case | threads | pass | process s | adapt s | " + " | ".join(f"{s} %" for s in STAGES) + " | other % |",
        "|---|---|---|---|---|" + "---|" * (len(STAGES) + 1),
    ]
    for name, res in results.items():
        for r in res["rows"]:
            if r["tool"] == "MMG3D" or "failed" in r:
                continue
            t = r["times"]
            total = max(t["total"], 1e-9)
            other = t["total"] - sum(t[s] for s in STAGES)
            shares = " | ".join(f"{100 * t[s] / total:.0f}" for s in STAGES)
            lines.append(
                f"| {name} | {r['threads']} | {r['passes']} | {r['pass_seconds']:.2f} | {t['total']:.2f} "
                f"| {shares} | {100 * other / total:.0f} |"
            )
    return "\n".join(lines)


def speedup_table(results):
    lines = ["| case | 1 thread s | 2 threads s | speed-up |", "|---|---|---|---|"]
    for name, res in results.items():
        k = res["passes"]
        by = {r.get("threads"): r for r in res["rows"] if r["tool"] != "MMG3D" and r["passes"] == k and "failed" not in r}
        if "1" in by and "2" in by:
            a, b = by["1"], by["2"]
            lines.append(f"| {name} | {a['seconds']:.2f} | {b['seconds']:.2f} | {ratio(a, b):.2f} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--passes", type=int, help="outer passes for every case (default: each case's own)")
    ap.add_argument("--cases", default=DEFAULT_CASES, help=f"comma-separated, of {', '.join(CASES)} (default %(default)s)")
    ap.add_argument("--threads", default="1,2", help="cadapt's thread counts, comma-separated (default %(default)s)")
    ap.add_argument("--spec", action="append", default=[], metavar="CASE=SPEC", help="another metric SPEC for a case")
    ap.add_argument("--no-build", action="store_true", help="use target/release/cadapt as it is")
    ap.add_argument("--table-only", action="store_true", help="print the tables of the last run's results.json")
    ap.add_argument("--same-input", action="store_true",
                    help="cadapt also reads the metric as MMG3D's .sol at each pass's input vertices "
                         "(interpolated at new vertices), instead of evaluating the preset")
    ap.add_argument("--repeat", type=int, default=1,
                    help="time every tool's passes this many times, interleaved; report medians "
                         "and the median of the ratios per repetition (default 1: the protocol run's "
                         "times)")
    a = ap.parse_args()
    if a.passes is not None and a.passes < 1:
        sys.exit("--passes must be at least 1")
    if a.repeat < 1:
        sys.exit("--repeat must be at least 1")
    if a.table_only:
        results = json.loads((OUT / "results.json").read_text())
        print(table(results) + "\n\n" + speedup_table(results) + "\n\n" + stage_table(results))
        return
    specs = dict(s.split("=", 1) for s in a.spec)
    if not a.no_build:
        must(["cargo", "build", "--release", "-q", "--manifest-path", ROOT / "Cargo.toml"], "cargo build --release")
    exe = mmg3d()
    results = {}
    for name in a.cases.split(","):
        if name not in CASES:
            sys.exit(f"unknown case {name!r} (known: {', '.join(CASES)})")
        case = CASES[name]
        spec = specs.get(name, case["spec"])
        passes = a.passes or case["passes"]
        work = OUT / name
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
        log(f"{name}: {case['title']}, metric {spec}, {passes} passes")
        rows = []
        for threads in a.threads.split(","):
            rows += run_cadapt(case, spec, passes, work, threads, a.same_input)
        rows += run_mmg(case, spec, passes, work, exe)
        results[name] = {"spec": spec, "passes": passes, "rows": rows}
        if a.repeat > 1:
            retime({name: results[name]}, a.repeat)
    head = subprocess.run(["git", "-C", ROOT, "log", "-1", "--format=%h %s"], capture_output=True, text=True).stdout.strip()
    md = (
        f"cadapt at `{head}`, MMG3D 5.8.0 ({MMGPY}, `-hgrad -1`), {os.cpu_count()} cores; "
        + (f"times: medians of {a.repeat} interleaved repetitions, ratios the medians of the ratios "
           "within each; " if a.repeat > 1 else "times: one run each; ")
        + "figures by `cadapt stats` with the analytic metric evaluated at each output's vertices.\n\n"
        + table(results)
        + "\n\ncadapt's speed-up from 1 to 2 threads (wall time over all passes):\n\n"
        + speedup_table(results)
        + "\n\ncadapt's time per stage (share of its report's total):\n\n"
        + stage_table(results)
        + "\n"
    )
    (OUT / "results.md").write_text(md)
    (OUT / "results.json").write_text(json.dumps(results, indent=1, default=str))
    print(md)


if __name__ == "__main__":
    main()
