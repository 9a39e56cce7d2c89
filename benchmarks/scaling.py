"""Strong scaling of a decomposed run over MPI ranks: one rank (the plain one-process run, the baseline) and
R ranks of the same scene, in one run; prints a table and asserts nothing.

    python benchmarks/scaling.py [--scene dam_break_3d] [--dp 0.028] [--ranks 1 2] [--steps 30] [--repeat 2]

For each rank count it starts ``mpiexec -n R`` on this script's worker, which builds the scene (the given
spacing), takes ``--warmup`` untimed steps (default 105: compilation, and the balance checks at steps 50 and
100, where the cuts move to the measured cost, as in any long run), then ``--steps`` timed ones, and reports:
particles, seconds per step, particle-steps per second, speed-up over one rank, halo particles per rank, the
share of the step spent exchanging, and the load imbalance (slowest rank's compute time over the mean). On
the CPU it also starts R independent one-rank runs side by side: their summed throughput over one run alone
is what the machine allows R ranks (shared memory bandwidth, and a virtual machine's cores), printed last.

The target: on 2 CPU ranks of a 2-core machine at about 10^5 particles (dam_break_3d at dp = 0.028 m:
31.8 k fluid + 67.6 k boundary particles), at least 1.8x one rank's throughput. On DualSPHysics' own
CaseDambreak (``--scene case_dambreak_3d``, its spacing), DualSPHysics 5.4 CPU on this machine kind: 0.805 s
per step on one thread, 0.419 s on two (128,310 fluid particles), printed beside the rows.
"""

import argparse
import json
import pathlib
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DUALSPHYSICS = {1: 128310 / 0.805, 2: 128310 / 0.419}  # fluid-particle-steps/s, CaseDambreak, CPU threads


def worker(args):
    import warp as wp

    from warp_sph import mpi, parallel
    from warp_sph.references import scene_file
    from warp_sph.scene import load_scene
    from warp_sph.simulation import Simulation

    scene = load_scene(scene_file(args.scene))
    if args.dp:
        scene.particle_spacing = args.dp
    comm = mpi.world()
    if comm is None:
        sim = Simulation(scene, device=args.device)
    else:
        sim = parallel.DistributedSimulation(scene, device=mpi.rank_device(comm, args.device), comm=comm)
    for _ in range(args.warmup):
        sim.step()
    if comm is not None:  # time the timed steps only
        sim.reset_timers()
        comm.Barrier()
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    wp.synchronize_device(sim.device)
    elapsed = time.perf_counter() - start
    stats = sim.parallel_stats() if comm is not None else {"ranks": 1}
    if comm is not None:
        elapsed = comm.allreduce(elapsed, op=mpi._op("MAX"))
    if sim.is_root:
        print(
            "RESULT "
            + json.dumps(
                dict(
                    stats,
                    fluid=sim.n_fluid,
                    boundary=sim.n_boundary,
                    s_per_step=elapsed / args.steps,
                    exchange_share=(max(stats.get("exchange_seconds_per_rank", [0.0])) / elapsed),
                )
            ),
            flush=True,
        )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scene", default="dam_break_3d", help="shipped scene name")
    p.add_argument("--dp", type=float, default=None, help="particle spacing [m] (default: 0.028 for dam_break_3d)")
    p.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--warmup", type=int, default=105)
    p.add_argument("--device", default="cpu")
    p.add_argument("--repeat", type=int, default=2, help="runs per rank count, alternated; the fastest is kept")
    p.add_argument("--json", help="also write the rows as JSON to this file")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.dp is None and args.scene == "dam_break_3d":
        args.dp = 0.028
    if args.worker:
        return worker(args)
    mpiexec = shutil.which("mpiexec")
    best = {}
    alone = {}  # independent one-rank runs side by side: seconds per step of each, the fastest set kept
    wide = max(args.ranks)
    worker_cmd = [sys.executable, __file__, "--worker", "--scene", args.scene, "--steps", str(args.steps)]
    worker_cmd += ["--warmup", str(args.warmup), "--device", args.device] + (["--dp", str(args.dp)] if args.dp else [])
    counts = args.ranks + (["alone"] if wide > 1 and args.device == "cpu" else [])
    for r in [r for _ in range(args.repeat) for r in counts]:  # alternated, so drifts hit every count
        cmd = list(worker_cmd)
        if r == "alone":
            times = _side_by_side(cmd, wide)
            if times and (not alone or max(times) < max(alone["times"])):
                alone = {"times": times}
            continue
        if r > 1:
            if mpiexec is None:
                print(f"{r} ranks: skipped, no mpiexec (pip install -e '.[mpi]')")
                continue
            cmd = [mpiexec, "-n", str(r)] + cmd
        out = subprocess.run(cmd, capture_output=True, text=True, check=False)
        row = _result(out.stdout) if out.returncode == 0 else None
        if row is None:
            print(f"{r} ranks failed (exit {out.returncode}):\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
            continue
        if r not in best or row["s_per_step"] < best[r]["s_per_step"]:
            best[r] = row
    rows = [best[r] for r in args.ranks if r in best]
    if not rows:
        return 1
    base = rows[0]["s_per_step"] if rows[0]["ranks"] == 1 else None
    print(
        f"\n{args.scene} (dp = {args.dp or 'as shipped'} m) on {args.device}, {args.steps} timed steps, fastest of "
        f"{args.repeat} alternated runs per rank count"
    )
    head = "ranks  fluid  boundary  s/step  particle-steps/s  fluid-steps/s  speed-up  halo/rank  exchange  imbalance"
    print(head)
    for row in rows:
        n = row["fluid"] + row["boundary"]
        speed = f"{base / row['s_per_step']:.2f}x" if base else "-"
        halo = row.get("halo_particles_per_rank", [0])
        print(
            f"{row['ranks']:5d}  {row['fluid']:5d}  {row['boundary']:8d}  {row['s_per_step']:6.3f}  "
            f"{n / row['s_per_step']:16.3g}  {row['fluid'] / row['s_per_step']:13.3g}  {speed:>8}  "
            f"{sum(halo) / len(halo):9.0f}  {100 * row['exchange_share']:7.1f}%  "
            f"{row.get('load_imbalance', 1.0):9.2f}"
        )
    if alone and base:
        # What the machine itself allows: the same run, one process per core, no communication at all.
        ceiling = sum(base / t for t in alone["times"])
        print(
            f"{wide} independent one-rank runs side by side: {', '.join(f'{t:.3f}' for t in alone['times'])} s/step "
            f"each, together {ceiling:.2f}x one run alone (the machine's ceiling for {wide} ranks)"
        )
    if args.scene == "case_dambreak_3d":
        for r, rate in DUALSPHYSICS.items():
            print(f"DualSPHysics 5.4 CPU, {r} thread(s): {rate:.3g} fluid-steps/s")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


def _result(stdout: str) -> dict | None:
    """The worker's RESULT row, or None when it printed none."""
    line = [ln for ln in stdout.splitlines() if ln.startswith("RESULT ")]
    return json.loads(line[0][7:]) if line else None


def _side_by_side(cmd: list, copies: int) -> list:
    """Seconds per step of ``copies`` one-rank workers started together ([] if any of them failed)."""
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(copies)]
    times = []
    for proc in procs:
        out, _ = proc.communicate()
        row = _result(out) if proc.returncode == 0 else None
        if row is not None:
            times.append(row["s_per_step"])
    return times if len(times) == copies else []


if __name__ == "__main__":
    sys.exit(main())
