"""Command line: ``python -m warp_sph SCENE.yaml [--device cpu|cuda:0] [--out DIR] [--end-time T] [--format ...]``,
``python -m warp_sph render OUTPUT_DIR ...`` (see :mod:`warp_sph.render`) and
``python -m warp_sph validate CASE ...`` (see :mod:`warp_sph.validate`) and ``python -m warp_sph new SCENE.yaml``
(see :mod:`warp_sph.starter`).

Exit status: 0 done, 1 the simulation failed (frames written so far stay valid), 2 invalid input,
130 interrupted (Ctrl-C; frames written so far stay valid).
"""

import argparse
import sys

from warp_sph import registry
from warp_sph.progress import CompileNotice, Progress, sig
from warp_sph.scene import SceneError, load_scene
from warp_sph.schema import describe

COMMANDS = """other commands:
  python -m warp_sph new SCENE.yaml [--dimensions 3]  write a commented starter scene to edit
  python -m warp_sph render OUTPUT_DIR [...]   render a run's frames to PNG, GIF or MP4 (render --help)
  python -m warp_sph validate CASE [...]       run a validation case against its reference (validate --help)
"""


def parse_formats(value: str) -> list:
    """``--format``: exporter names separated by commas (``both`` = vtk,usd)."""
    names = ["vtk", "usd"] if value == "both" else [v.strip() for v in value.split(",") if v.strip()]
    bad = [n for n in names if n not in registry.EXPORTERS]
    if bad or not names:
        raise SceneError(
            "--format",
            f"unknown format {value!r} (valid: {', '.join(registry.EXPORTERS)}, both, or a comma list)",
            "command line",
        )
    return names


def check_device(name: str) -> str:
    """``--device``: ``cpu``, ``cuda`` or ``cuda:N``; anything else (``gpu``, ``cuda0``) is refused with the
    spelling Warp expects."""
    import re

    if name == "cpu" or re.fullmatch(r"cuda(:\d+)?", name):
        return name
    hint = " (the GPU is cuda:0)" if name.lower() in ("gpu", "cuda0", "nvidia") else ""
    raise SceneError("--device", f"unknown device {name!r}: use cpu, cuda or cuda:N{hint}", "command line")


def _parser():
    p = argparse.ArgumentParser(
        prog="python -m warp_sph",
        description="Run an SPH scene and write its frames (VTK, USD).",
        epilog=COMMANDS,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", nargs="?", help="scene file (YAML)")
    p.add_argument("--device", help="Warp device, e.g. cpu or cuda:0 (default: the GPU if there is one)")
    p.add_argument("--out", help="output directory (default: the scene's output.directory)")
    p.add_argument("--end-time", type=float, help="simulated time to reach [s] (default: the scene's time.end)")
    p.add_argument(
        "--format", help=f"exporters, overriding output.formats: {', '.join(registry.EXPORTERS)}, both, or a comma list"
    )
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.add_argument("--verbose", action="store_true", help="also show Warp's own messages (banner, module loads)")
    p.add_argument("--check", action="store_true", help="validate and build the particles, print what would run, stop")
    p.add_argument(
        "--checkpoint-every",
        metavar="T|Nf",
        help="write the full solver state every T simulated seconds (rounded to frames) or every N frames ('10f')",
    )
    p.add_argument(
        "--resume", metavar="DIR", help="continue the run in output directory DIR from its latest checkpoint"
    )
    p.add_argument("--help-scene", action="store_true", help="print every scene key with its type, unit and default")
    return p


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "render":
        from warp_sph.render import main as render_main

        return render_main(argv[1:])
    if argv and argv[0] == "validate":
        from warp_sph.validate import main as validate_main

        return validate_main(argv[1:])
    if argv and argv[0] == "new":
        from warp_sph.starter import main as new_main

        return new_main(argv[1:])
    args = _parser().parse_args(argv)
    if args.help_scene:
        print("Scene keys (YAML); vectors have `dimensions` components:\n")
        print("\n".join(describe()))
        return 0
    if not args.scene and not args.resume:
        _parser().print_usage(sys.stderr)
        print("error: a scene file is required", file=sys.stderr)
        return 2
    try:
        scene = load_scene(args.scene) if args.scene else None
        if args.end_time is not None and not args.end_time > 0.0:
            raise SceneError("--end-time", f"must be > 0 s, got {args.end_time!r}", args.scene or "command line")
        if args.checkpoint_every is not None:
            _checkpoint_frames(args.checkpoint_every, 1.0)
        if args.format is not None:
            parse_formats(args.format)
        if args.device is not None:
            check_device(args.device)
    except SceneError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return run(scene, args)


def _checkpoint_frames(value: str, fps: float) -> int:
    """Frames between checkpoints from ``--checkpoint-every`` (seconds, or frames with an ``f`` suffix)."""
    try:
        if value.endswith("f"):
            frames = int(value[:-1])
        else:
            seconds = float(value)
            if not seconds > 0.0:
                raise ValueError
            frames = max(1, round(seconds * fps))
        if frames < 1:
            raise ValueError
    except ValueError:
        raise SceneError(
            "--checkpoint-every", f"must be a time > 0 [s] or a frame count like '10f', got {value!r}", "command line"
        ) from None
    return frames


def run(scene, args) -> int:
    # Imported after validation so that a bad scene is refused without starting Warp.
    from warp_sph import mpi
    from warp_sph.simulation import init_warp

    init_warp(verbose=args.verbose)
    try:
        comm = mpi.world()  # None unless started by mpiexec on several ranks
    except SceneError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    root = comm is None or comm.rank == 0
    say = print if root else (lambda *a, **k: None)  # rank 0 speaks for every rank
    # Watched until the run ends: kernels compile at construction and at their first launch.
    with CompileNotice(args.device or "the default device", quiet=args.quiet or not root) as notice:
        return _run(scene, args, comm, root, say, notice)


def _run(scene, args, comm, root, say, notice) -> int:
    import math

    from warp_sph import checkpoint, mpi, parallel
    from warp_sph.io.output import OutputWriter, resolve_directory
    from warp_sph.simulation import Simulation, SimulationError, default_device

    kind = parallel.DistributedSimulation if comm is not None else Simulation
    extra = {"comm": comm} if comm is not None else {}
    try:
        device = mpi.rank_device(comm, args.device) if comm is not None else (args.device or default_device())
        notice.device = device
        if args.resume:
            latest = checkpoint.latest(args.resume)
            if latest is None:
                say(
                    f"error: {args.resume}: no checkpoint to resume from (none in {checkpoint.FOLDER}/)",
                    file=sys.stderr,
                )
                return 2
            sim = kind.from_checkpoint(latest, device=device, **extra)
            scene = sim.scene
        else:
            sim = kind(scene, device=device, **extra)
    except SceneError as err:
        say(f"error: {err}", file=sys.stderr)
        return 2
    except (RuntimeError, ValueError, OSError):
        import warp as wp

        if (args.device or "").startswith("cuda") and not wp.is_cuda_available():
            err = "Warp sees no CUDA GPU on this machine (run with --device cpu)"
        say(f"error: cannot start on device {args.device or 'default'!r}: {err}", file=sys.stderr)
        return 2
    if args.end_time is not None:
        scene.time.end = float(args.end_time)
    formats = parse_formats(args.format) if args.format else scene.output.formats
    out_dir = resolve_directory(scene, args.resume or args.out)
    if args.checkpoint_every:
        sim.checkpoint_every = _checkpoint_frames(args.checkpoint_every, scene.output.fps)
    every = sim.checkpoint_every  # a resumed run keeps its first run's interval unless given one
    if sim.scheme.weakly_compressible:
        stepping = f"c0 = {sim.model.c0:.4g} m/s, first dt = {sim.dt:.3g} s"
        reason = sim.model.c0_reason
    else:  # no sound speed: the step follows the fastest particle
        stepping = f"{scene.solver.scheme}, first dt = {sim.dt:.3g} s"
        reason = f"dt = cfl dp / max |v|, at most solver.dt_max = {scene.solver.dt_max:g} s"
    if args.check:
        n = sim.n_fluid + sim.n_boundary
        memory = sim.device_bytes
        say(
            f"{scene.name}: valid. {sim.model.dimensions}D, {sim.n_fluid} fluid + {sim.n_boundary} boundary particles, "
            f"dp = {sim.model.dp:g} m, h = {sim.model.h:g} m ({scene.solver.kernel}, support {sim.model.support:g} m), "
            f"{stepping}, about {sim.model.fluid_height:g} m of water; "
            f"end time {scene.time.end:g} s (about {scene.time.end / sim.dt:.0f} steps), "
            f"{int(scene.time.end * scene.output.fps + 1e-9) + 1} frames as {', '.join(formats) or 'nothing'} to "
            f"{out_dir}; device memory {memory / 2**20:.1f} MiB ({memory / n:.0f} bytes per particle)."
        )
        for line in sim.model.geometry_log or []:
            say(f"  mesh {line}")
        if comm is not None:
            say(f"  {_ranks_line(sim)}")
        return 0
    end = scene.time.end
    n_frames = int(math.floor(end * scene.output.fps + 1e-9))
    if n_frames < end * scene.output.fps * (1.0 - 1e-12):
        n_frames += 1  # the final state, between two frame times, is written as the last frame
    if not args.quiet:
        say(
            f"warp_sph: {scene.name} on {sim.device} ({sim.device.name}): {sim.n_fluid} fluid + {sim.n_boundary} "
            f"boundary particles, dp = {sim.model.dp:g} m, h = {sim.model.h:g} m, {stepping} ({reason}); "
            f"to t = {end:g} s in about {max(0.0, end - sim.time) / sim.dt:.0f} steps; writing "
            f"{', '.join(formats) or 'nothing'} to {out_dir}",
            flush=True,
        )
        for line in sim.model.geometry_log or []:
            say(f"  mesh {line}", flush=True)
        if comm is not None:
            say(f"  {_ranks_line(sim)}", flush=True)
    info = sim.run_info(resume=bool(args.resume))  # collective on several ranks (gathers the walls)
    try:
        writer = OutputWriter(out_dir, formats, info) if root else _NoWriter()
        failed = 0
    except OSError as err:
        say(f"error: cannot write to output directory {out_dir}: {err}", file=sys.stderr)
        failed = 1
    if comm is not None:  # every rank returns when rank 0 cannot write
        failed = comm.allreduce(failed, op=mpi._op("MAX"))
    if failed:
        return 2
    progress = Progress(sim, end, n_frames, args.quiet or not root)
    probes = None
    if scene.probes:
        from warp_sph.probes import ProbeWriter

        probes = ProbeWriter(sim, out_dir, resume=bool(args.resume))

    def on_frame(s, k):
        fields = s.fluid()  # collective on several ranks: rank 0 gets every particle, the others None
        walls = s.boundary() if s.motion is not None else None  # moving walls go into every frame too
        if not root:
            if every and k > 0 and k % every == 0:
                checkpoint.save(s, out_dir, k)  # takes part in the gather
            return
        if walls is not None:
            fields["boundary"] = walls
        writer.write_frame(s.time, fields)
        if every and k > 0 and k % every == 0:
            writer.save()
            checkpoint.save(s, out_dir, k)
        progress(s, k)

    status, reason = 0, "finished"
    try:
        sim.run(end, on_frame=on_frame, on_sample=probes)
    except SimulationError as err:  # raised on every rank alike (the checks are reduced): rank 0 says it
        say(f"error: {err}", file=sys.stderr)
        status, reason = 1, "failed"
    except OSError as err:
        print(f"error: writing output in {out_dir} failed at t = {sim.time:.6g} s: {err}", file=sys.stderr)
        status, reason = 1, "output failed"
        if comm is not None:  # only rank 0 writes: the others wait in the next exchange, so stop them all
            writer.close(dict(status=reason))
            comm.Abort(1)
    except KeyboardInterrupt:
        print(f"interrupted at t = {sim.time:.6g} s, step {sim.steps}", file=sys.stderr)
        status, reason = 130, "interrupted"
        if comm is not None:  # the ranks may stand at different places: end them all, frames stay valid
            comm.Abort(130)
    summary = dict(sim.summary(), status=reason)
    writer.close(summary)
    if root:
        sim.write_escaped(out_dir)
    if probes is not None:
        probes.close()
    rate = sim.steps * (sim.n_fluid + sim.n_boundary) / sim.wall_time if sim.wall_time > 0 else 0.0
    say(
        f"{scene.name} {reason}: {sim.time:.6g} s simulated in {sim.steps} steps and {sim.wall_time:.1f} s of wall "
        f"time on {sim.device} ({sig(sim.steps / max(sim.wall_time, 1e-9))} steps/s, {rate:.3g} particle-steps/s); "
        f"{sim.n_fluid} fluid and {sim.n_boundary} boundary particles"
        + (f" ({len(sim.escaped)} escaped: escaped.csv)" if sim.escaped else "")
        + f"; {writer.frames} frame(s) written to "
        f"{out_dir}."
    )
    return status


def _ranks_line(sim) -> str:
    """How a decomposed run is cut: ranks, axis, cuts, halo width."""
    s = sim.slabs
    cuts = ", ".join(f"{c:.4g}" for c in s.cuts)
    return (
        f"{sim.size} ranks: slabs along {'xyz'[s.axis]} cut at {cuts} m (balanced by weighted particle count, then "
        f"by measured cost), halo {s.halo:.4g} m; output gathered on rank 0"
    )


class _NoWriter:
    """The output writer of ranks other than 0, which write nothing."""

    frames = 0

    def write_frame(self, time, fields):
        pass

    def save(self):
        pass

    def close(self, summary):
        pass


if __name__ == "__main__":
    sys.exit(main())
