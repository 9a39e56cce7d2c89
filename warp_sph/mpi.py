"""MPI, only when a run is started by mpiexec on several ranks: the launcher's rank count (read without
initialising MPI), the world communicator, and a guard that ends every rank when one fails."""

import os
import sys
import traceback

from warp_sph.errors import SceneError

_SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE", "SLURM_NTASKS")


def launched_size() -> int:
    """Ranks this process was started among by mpiexec (1 when started on its own), from the launcher's
    environment, without initialising MPI."""
    for name in _SIZE_VARIABLES:
        value = os.environ.get(name)
        if value and value.isdigit():
            return int(value)
    return 1


def world():
    """MPI's world communicator when this process is one of several ranks, else None.

    Raises:
        SceneError: started by mpiexec with several ranks but mpi4py is not installed.
    """
    if launched_size() <= 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise SceneError(
            "mpiexec",
            "started on several ranks but mpi4py is not installed: pip install -e '.[mpi]' (mpi4py and MPICH)",
            "command line",
        ) from None
    comm = MPI.COMM_WORLD
    return comm if comm.size > 1 else None


def rank_device(comm, device: str | None) -> str:
    """The device of this rank: ``cpu``, or node-local GPU r for node-local rank r when ``device`` is ``cuda``
    (or unset on a machine with GPUs).

    Raises:
        SceneError: on every rank, when some rank has no GPU of its own.
    """
    import warp as wp

    from warp_sph.simulation import init_warp

    init_warp()
    local = comm.Split_type(_shared_type(), key=comm.rank)
    local_rank, local_size = local.rank, local.size
    local.Free()
    gpus = wp.get_cuda_device_count()
    if device is None:
        device = "cuda" if gpus > 0 else "cpu"
    if device == "cpu":
        return "cpu"
    if not device.startswith("cuda"):
        raise SceneError("--device", f"unknown device {device!r} for a run on several ranks (cpu or cuda)")
    ok = comm.allreduce(int(local_rank < gpus), op=_op("MIN"))
    if not ok:
        raise SceneError(
            "--device",
            f"{device}: {local_size} ranks on a node with {gpus} GPU(s); each rank needs a GPU of its own "
            f"(start at most {gpus} ranks per node, or use --device cpu)",
            "command line",
        )
    return f"cuda:{local_rank}"


def _shared_type():
    from mpi4py import MPI

    return MPI.COMM_TYPE_SHARED


def _op(name: str):
    from mpi4py import MPI

    return getattr(MPI, name)


def guarded(main) -> int:
    """Runs ``main()`` on one rank of several; an error that escapes it on this rank prints its traceback and
    aborts every rank (the others would otherwise wait for this one forever). Frames already written stay
    valid: every file is written atomically."""
    try:
        return main()
    except SystemExit:
        raise
    except BaseException:
        traceback.print_exc()
        sys.stderr.flush()
        from mpi4py import MPI

        MPI.COMM_WORLD.Abort(1)
        return 1
