"""Measure every hot path with ``sgbench bench`` and write the one dated table of docs/speed.md.

Each row is one ``sgbench bench ...`` command (run in a process of its own, as a user runs it,
with ``--json``), its figure and the bare baseline it ran beside in the same process; the table
goes between the ``<!-- speed-table -->`` markers of docs/speed.md with the date, the commit, the
CPU and the load average around the whole measurement (the ratios are what compare across
machines; the absolute figures are this machine's).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/speed_table.py            # about 25 minutes on 2 cores
    .venv/bin/python scripts/speed_table.py --only env,startup           # some rows (the others stay)
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "speed.md"
START, END = "<!-- speed-table:start -->", "<!-- speed-table:end -->"

TRAIN = [(task, protocol, cold, start) for start in (None, 3.0) for protocol in (1, 2)
         for task in ("pole", "two-wall", "random-chairs") for cold in ((False, True) if protocol == 2 else (False,))
         if not (cold and start)]
"""sac-cirl's training rows: (task, protocol, cold layout store, the curriculum's first start distance in m or
None for the standard's): from the first level, from a cold store, and at the last distance level (3.0 m,
where the literal rule spends most of the budget)."""


def rows_of(rows: list[str], part: str) -> list[str]:
    """The table rows (without their leading ``| ``) of one part: those whose benchmark cell is
    ``bench <part>``, with or without options (```bench env --protocol 2```)."""
    return [r for r in rows if re.match(rf"`bench {re.escape(part)}[` ]", r)]


def _bench(sgbench: str, args: list[str]):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        command = [sgbench, "bench", *args, "--json", str(out), "--quiet"]
        run = subprocess.run(command, capture_output=True, text=True)
        if run.returncode != 0 or not out.exists():
            raise SystemExit(f"`{' '.join(['sgbench', 'bench', *args])}` failed (exit {run.returncode}):\n"
                             f"{run.stderr[-2000:]}")
        return json.loads(out.read_text())


def _cell(value: float, unit: str, digits: int = 1) -> str:
    return f"{value:,.{digits}f} {unit}"


def rows_env(sgbench):
    rows = []
    for r in _bench(sgbench, ["env", "--task", "pole"]):
        rows.append((f"`bench env` ({r['track']} track)", "env steps/s, pole, one process",
                     _cell(r["env_steps_per_s"], "steps/s", 0), _cell(r["bare_steps_per_s"], "steps/s", 0) +
                     " (bare SAPIEN)", f"{r['ratio']:.2f}"))
    for r in _bench(sgbench, ["env", "--task", "two-wall", "--protocol", "2"]):
        if r["track"] == "state":
            rows.append(("`bench env --protocol 2`", "a reset onto a new two-wall layout",
                         _cell(r["reset_ms"], "ms"), _cell(r["reset_cached_ms"], "ms") + " (same layout again)",
                         f"{r['reset_ms'] / r['reset_cached_ms']:.1f}"))
    return rows


def rows_graph(sgbench):
    rows = []
    for r in _bench(sgbench, ["graph", "--task", "two-wall"]):
        if r["kind"] == "builder" or r["name"] in ("target", "scene", "attention"):
            rows.append((f"`bench graph` ({r['kind']} {r['name']})", r["detail"] or "two-wall",
                         _cell(1e3 * r["seconds"], "ms", 2), _cell(1e3 * r["bare_seconds"], "ms", 2), f"{r['ratio']:.1f}"))
    return rows


def rows_eval(sgbench):
    r = _bench(sgbench, ["eval", "--task", "pole", "--protocol", "2", "--episodes", "20"])
    share = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["share"].items())
    return [("`bench eval` (oracle)", f"pole v2 test episodes; {share}", _cell(r["episodes_per_s"], "episodes/s", 2),
             "-", "-")]


def rows_train(sgbench, steps: int):
    rows = []
    for task, protocol, cold, start in TRAIN:
        args = ["train", "--agent", "sac-cirl", "--task", task, "--protocol", str(protocol), "--steps", str(steps)]
        args += (["--cold-store"] if cold else []) + (["--start-distance", f"{start:g}"] if start else [])
        r = _bench(sgbench, args)
        where = (", cold store" if cold else "") + (f", starts at {start:g} m" if start else "")
        rows.append((f"`bench train` (sac-cirl, {task}, v{protocol}{where})",
                     f"{r['features']} features, [256, 256], batch 256, {steps} steps",
                     _cell(r["steps_per_s"], "steps/s"), _cell(r["bare_steps_per_s"], "steps/s") + " (bare SB3 SAC)",
                     f"{r['ratio']:.2f}"))
    r = _bench(sgbench, ["train", "--agent", "dagger", "--task", "pole", "--steps", str(steps)])
    rows.append(("`bench train` (dagger, pole, v1)", f"{r['features']} features, the standard settings, {steps} steps",
                 _cell(r["steps_per_s"], "steps/s"), _cell(r["bare_steps_per_s"], "steps/s") + " (bare SB3 SAC)",
                 f"{r['ratio']:.2f}"))
    return rows


def rows_leaderboard(sgbench):
    r = _bench(sgbench, ["leaderboard", "--rounds", "1"])
    return [("`bench leaderboard`", f"the committed rows ({r['episodes']:,} episodes of {r['runs']} runs): load, "
             "tables, files", _cell(r["total_s"], "s"), _cell(r["bare_s"], "s") + " (bare read)", f"{r['ratio']:.1f}")]


def rows_startup(sgbench):
    return [(f"`bench startup` (`{r['command']}`)", "a fresh process", _cell(r["seconds"], "s", 2),
             _cell(r["bare_seconds"], "s", 2) + " (`python -c pass`)", f"{r['ratio']:.1f}")
            for r in _bench(sgbench, ["startup"])]


PARTS = {"env": rows_env, "graph": rows_graph, "eval": rows_eval, "train": rows_train,
         "leaderboard": rows_leaderboard, "startup": rows_startup}


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _commit() -> str:
    run = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True, text=True)
    return run.stdout.strip() or "unknown"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default=",".join(PARTS), help="comma-separated parts (default: %(default)s)")
    p.add_argument("--train-steps", type=int, default=1000, help="steps of each training row (default: %(default)s)")
    p.add_argument("--sgbench", default=str(Path(sys.executable).parent / "sgbench"))
    args = p.parse_args(argv)
    parts = [x for x in args.only.split(",") if x]
    unknown = [x for x in parts if x not in PARTS]
    if unknown:
        print(f"error: --only {','.join(unknown)}: unknown; valid: {', '.join(PARTS)}", file=sys.stderr)
        return 2
    text = PAGE.read_text()
    if START not in text or END not in text:
        print(f"error: {PAGE} has no {START} ... {END} markers", file=sys.stderr)
        return 2
    old_rows = re.findall(r"^\| (`bench [a-z]+`.*)$", text.split(START, 1)[1].split(END, 1)[0], flags=re.M)
    load0 = os.getloadavg()[0]
    new = {}
    for part in PARTS:
        if part in parts:
            print(f"measuring {part} ...", flush=True)
            new[part] = [f"{a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in
                         (PARTS[part](args.sgbench, args.train_steps) if part == "train" else PARTS[part](args.sgbench))]
        else:
            new[part] = rows_of(old_rows, part)
    load1 = os.getloadavg()[0]
    stamp = (f"Measured {datetime.date.today().isoformat()} at commit `{_commit()}` on {_cpu()} "
             f"({os.cpu_count()} cores), load average {load0:.1f} -> {load1:.1f} "
             f"(`scripts/speed_table.py{' --only ' + args.only if args.only != ','.join(PARTS) else ''}`).")
    if args.only != ",".join(PARTS):  # the rows not measured keep the line that dates them
        old_stamp = next((line for line in text.split(START, 1)[1].splitlines() if line.startswith("Measured ")), "")
        old_stamp = old_stamp.split(" The other rows: ", 1)[-1].removeprefix("measured ").removeprefix("Measured ")
        if old_stamp:
            stamp += " The other rows: measured " + old_stamp
    table = [stamp, "", "| benchmark | what | measured | bare baseline (same run) | ratio |", "|---|---|---|---|---|"]
    table += ["| " + r for part in PARTS for r in new[part]]
    head, rest = text.split(START, 1)
    PAGE.write_text(head + START + "\n" + "\n".join(table) + "\n" + END + rest.split(END, 1)[1])
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
