#!/usr/bin/env python3
"""DualSPHysics' own dam break against this solver's, both in one window (issue 24).

Runs, alternating and best of N (by wall time), at each thread count:

- GenCase + DualSPHysics 5.4 CPU on examples/main/01_DamBreak/CaseDambreak_Def.xml, with
  TimeMax and TimeOut set to the simulated time (0.005 s by default);
- `sph-thermal run` on benches/cases/dambreak_dualsphysics.toml (same geometry, kernel,
  smoothing length, viscosity and density diffusion; energy equation on);
- `sph-thermal check` on the same case (its set-up, as an engineer runs it first);

and prints one Markdown table: wall time, CPU time, peak resident memory (the kernel's
`ru_maxrss` of each process) and bytes a particle, and the whole-run ratio.

The peer is built outside this project (never commit it): see the issue, or the README's
performance section. Usage:

    .venv/bin/python scripts/bench_dualsphysics.py --gencase PATH --dualsphysics PATH \
        --case-xml PATH/CaseDambreak_Def.xml [--repeats 3] [--threads 2 1]
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "benches" / "cases" / "dambreak_dualsphysics.toml"


@dataclass
class Proc:
    """One process's wall time [s], CPU time [s] and peak resident memory [bytes]."""

    wall: float
    cpu: float
    peak: int
    out: str


def measure(cmd: list[str], cwd: Path, env: dict[str, str]) -> Proc:
    """Runs `cmd` to its end; fails with its output when it fails."""
    t0 = time.perf_counter()
    p = subprocess.Popen(
        cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    out = p.stdout.read() if p.stdout else ""
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed with code {p.returncode}:\n{out[-3000:]}")
    return Proc(wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024, out)


@dataclass
class Peer:
    gencase: Proc
    run: Proc
    particles: int
    steps: int

    @property
    def wall(self) -> float:
        return self.gencase.wall + self.run.wall


@dataclass
class Ours:
    run: Proc
    check: Proc
    particles: int
    steps: int
    setup: float
    extra: list[str] = field(default_factory=list)


def peer_once(gencase: Path, dsph: Path, xml: Path, sim_time: float, threads: int) -> Peer:
    with tempfile.TemporaryDirectory(prefix="dsph_") as tmp:
        tmp = Path(tmp)
        text = xml.read_text()
        for key in ("TimeMax", "TimeOut"):
            text, n = re.subn(
                rf'(key="{key}" value=")[^"]*(")', rf"\g<1>{sim_time}\g<2>", text
            )
            if n != 1:
                sys.exit(f"{xml}: no single {key} parameter to set")
        (tmp / "Case_Def.xml").write_text(text)
        env = dict(os.environ)
        # GenCase and DualSPHysics look for their shared libraries beside themselves.
        env["LD_LIBRARY_PATH"] = f"{dsph.parent}:{gencase.parent}:" + env.get("LD_LIBRARY_PATH", "")
        g = measure([str(gencase), "Case_Def", "out/Case", "-save:all"], tmp, env)
        r = measure(
            [str(dsph), "out/Case", "out", f"-ompthreads:{threads}", "-svres"], tmp, env
        )
        m = re.search(r"Particles of simulation \(initial\):\s*([\d,]+)", r.out)
        particles = int(m.group(1).replace(",", "")) if m else 0
        # The PART table's rows: part number (00001), part time, total steps, steps,
        # particles, ...
        steps = 0
        for line in r.out.splitlines():
            cols = line.split()
            if len(cols) > 4 and re.fullmatch(r"\d{5}", cols[0]):
                steps = int(cols[2].replace(",", ""))
        return Peer(g, r, particles, steps)


def ours_once(exe: Path, threads: int) -> Ours:
    with tempfile.TemporaryDirectory(prefix="sph_") as tmp:
        env = dict(os.environ)
        r = measure(
            [str(exe), "--threads", str(threads), "run", str(CASE), "-q", "-o", tmp],
            ROOT,
            env,
        )
        c = measure([str(exe), "--threads", str(threads), "check", str(CASE)], ROOT, env)
    m = re.search(r"(\d+) steps, (\d+) particles", r.out)
    s = re.search(r"set-up ([\d.]+) s", r.out)
    if not m:
        sys.exit(f"cannot read the step and particle counts from:\n{r.out}")
    return Ours(r, c, int(m.group(2)), int(m.group(1)), float(s.group(1)) if s else float("nan"))


def mb(b: int) -> str:
    return f"{b / 1e6:.1f} MB"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gencase", type=Path, required=True)
    ap.add_argument("--dualsphysics", type=Path, required=True)
    ap.add_argument("--case-xml", type=Path, required=True)
    ap.add_argument("--exe", type=Path, default=ROOT / "target" / "release" / "sph-thermal")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, nargs="+", default=[2, 1])
    ap.add_argument("--time", type=float, default=0.005, help="simulated time [s]")
    a = ap.parse_args()
    for p in (a.gencase, a.dualsphysics, a.case_xml, a.exe):
        if not p.is_file():
            sys.exit(f"{p}: no such file")
    if a.repeats < 1:
        sys.exit("--repeats: at least 1")
    if not (math.isfinite(a.time) and a.time > 0):
        sys.exit(f"--time {a.time}: expected a positive, finite simulated time [s]")
    if any(t < 1 for t in a.threads):
        sys.exit(f"--threads {a.threads}: each at least 1")

    print(
        f"# {datetime.date.today()}, {platform.node()}, {os.cpu_count()} cores, "
        f"{platform.processor() or platform.machine()}; best of {a.repeats}, alternating"
    )
    for threads in a.threads:
        peers, ours = [], []
        for k in range(a.repeats):
            peers.append(peer_once(a.gencase, a.dualsphysics, a.case_xml, a.time, threads))
            ours.append(ours_once(a.exe, threads))
            print(
                f"  {threads} thread(s), round {k + 1}: DualSPHysics {peers[-1].wall:.2f} s, "
                f"sph-thermal {ours[-1].run.wall:.2f} s",
                flush=True,
            )
        p = min(peers, key=lambda x: x.wall)
        o = min(ours, key=lambda x: x.run.wall)
        pp = max(p.gencase.peak, p.run.peak)
        print(f"\n{threads} thread(s), {a.time} s simulated:\n")
        print("| | particles | steps | wall time | CPU time | peak resident memory |")
        print("|---|---|---|---|---|---|")
        print(
            f"| GenCase + DualSPHysics 5.4 CPU | {p.particles:,} | {p.steps} | "
            f"{p.gencase.wall:.2f} s + {p.run.wall:.2f} s | "
            f"{p.gencase.cpu + p.run.cpu:.1f} s | {mb(pp)} ({pp / max(p.particles, 1):.0f} B/particle) |"
        )
        print(
            f"| `sph-thermal run` | {o.particles:,} | {o.steps} | {o.run.wall:.2f} s "
            f"(set-up {o.setup:.2f} s) | {o.run.cpu:.1f} s | "
            f"{mb(o.run.peak)} ({o.run.peak / o.particles:.0f} B/particle) |"
        )
        print(
            f"| `sph-thermal check` | {o.particles:,} | | {o.check.wall:.2f} s | "
            f"{o.check.cpu:.1f} s | {mb(o.check.peak)} |"
        )
        print(
            f"\nwhole run, sph-thermal / DualSPHysics: {o.run.wall / p.wall:.2f}x by wall time, "
            f"{o.run.cpu / (p.gencase.cpu + p.run.cpu):.2f}x by CPU time; per particle-step "
            f"{(o.run.wall / (o.particles * max(o.steps, 1))) / (p.wall / (p.particles * max(p.steps, 1))):.2f}x\n",
            flush=True,
        )


if __name__ == "__main__":
    main()
