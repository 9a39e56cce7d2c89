"""Runs over several ranks: one scene cut into slabs of cells along one axis, one slab per MPI rank.

``mpiexec -n R python -m warp_sph scene.yaml`` runs R ranks; without mpiexec nothing here is imported. Each
rank builds the same model, owns the particles whose position lies in its slab, and holds copies of the
other ranks' particles within the halo width of its slab (the *halo*). Its scheme steps owned and halo
particles alike, with no communication inside ``Scheme.step``; between steps:

ownership   After a step a particle belongs to the rank whose slab holds its new position. That rank
            already holds it: owned, or a halo copy whose values it computed exactly as the owner did
            (the halo is wider than what a step's update depends on by more than a step's displacement),
            so no particle is sent on migration; a checked total count catches any that went missing.
halo        Each rank sends every rank the copies of its owned particles within that rank's halo width
            (and their periodic images along a periodic cut axis); last step's copies are dropped.
time step   The minimum over the ranks (allreduce); each rank's bound comes from the particles in its slab
            only (``SphConstants.own_min``/``own_max``), so halo copies neither repeat nor distort it.
half step   A symplectic step's predictor leaves every halo copy's half-step record wrong wherever its
            neighbourhood is cut off; the scheme hands the records out (``Scheme.halfway``) and each rank sends
            the records of the copies it sent at the step's start, so halo copies need no first rates
            evaluation and the halo is one support shallower (not along a periodic cut axis).
balance     Cuts (``warp_sph.slabs``) are planes ``SUBPLANES`` per cell of the grid, placed at the start so
            each slab carries an equal share of the weighted particle count (fluid 1, boundary
            ``BOUNDARY_WEIGHT``: what a wall particle costs in the passes). Every ``REBALANCE_EVERY`` steps
            each plane's weight is scaled by the measured compute seconds per weight of the rank holding it;
            when the costliest slab carries more than ``IMBALANCE`` times the mean, the cuts move and
            particles migrate to their new owners.
checks      Counts are reduced over the ranks, so every rank stops together with one message.
output      Gathered: rank 0 writes frames, probes, run.json and checkpoints exactly as one rank would, so a
            run can be resumed on any number of ranks.

The halo width is ``depth`` supports plus ``HALO_MARGIN``, where ``Scheme.halo_depth_of`` counts the chained
passes over neighbours in one step (from the half step on, where the half step is refreshed; each widens what
an owned particle's update depends on by one support), and the margin bounds how far a particle moves in a
step.

Communication is host-staged mpi4py (pickled NumPy arrays). Between balance checks only the cut-axis
coordinates and the rows to send cross from the device to the host, and only the received rows back: the
owned rows are compacted on the device (``kernels/exchange.py``, through the scheme's idle scratch). At a
balance check, every 25 steps, the whole state goes through the host, since particles may migrate. The
half-step refresh sends the halo rows' two 16-byte records each way, picked and placed on the device by id.
"""

import dataclasses
import math
import time as _time

import numpy as np
import warp as wp

from warp_sph import registry
from warp_sph.errors import SceneError
from warp_sph.mpi import _op, world
from warp_sph.schemes.base import reach
from warp_sph.simulation import Simulation
from warp_sph.slabs import HALO_MARGIN, cut_axis, decompose

REBALANCE_EVERY = 25  # steps between two balance checks
IMBALANCE = 1.02  # costliest slab / mean cost above which the cuts move


class DistributedSimulation(Simulation):
    """A :class:`~warp_sph.simulation.Simulation` of one rank of a decomposed run (see the module docstring).

    Every rank calls the same methods in the same order: stepping, checks and reading (``fluid``,
    ``boundary``, ``wall_forces``, ``checkpoint_arrays``) are collective. Reading returns the gathered
    particles on rank 0 and None elsewhere.

    Args:
        scene: As for :class:`Simulation`.
        device: This rank's device (see :func:`rank_device`).
        comm: The MPI communicator (default: the world).

    Attributes:
        slabs: The :class:`Slabs` in force.
        exchange_seconds: Wall time spent exchanging between steps [s].
        compute_seconds: Wall time spent in the steps themselves [s].
        halo_total: Sum over steps of this rank's halo particles (mean = halo_total / exchanges).
        exchanges: Exchanges done.
        rebalances: Times the cuts moved.
    """

    def __init__(self, scene, device=None, comm=None):
        self.comm = comm if comm is not None else world()
        self.rank, self.size = self.comm.rank, self.comm.size
        self.exchange_seconds = self.compute_seconds = 0.0
        self._compute_mark = None  # compute_seconds at the last balance check
        self.halo_total = self.exchanges = self.rebalances = 0
        self.n_halo = 0
        # The ids of the last exchange's halo copies, per rank: sent to it, received from it, each with its rows
        # (the half-step refresh sends the same rows again).
        self._sent = self._got = self._sent_rec = self._got_rec = None
        self._row = self._missing = None  # the half-step refresh's id -> row map [model.n], not-held count
        self.refresh = False  # whether halo copies get their owners' half-step records (set with the slabs)
        super().__init__(scene, device)

    # --- set-up --------------------------------------------------------------------------------------
    @property
    def is_decomposed(self) -> bool:
        return True

    @property
    def is_root(self) -> bool:
        return self.rank == 0

    def _new_scheme(self, particles: int = None):
        cls = registry.resolve(registry.SCHEMES, self.scene.solver.scheme)
        if cls.halo_depth_of(self.scene) is None:
            raise SceneError(
                "solver.scheme", f"{self.scene.solver.scheme!r} cannot run on several ranks", self.scene.source
            )
        model = self.model
        if not hasattr(self, "slabs"):
            axis = cut_axis(model)
            if model.period is not None and model.period[axis] > 0:
                # the local grid is open along the cut: images come as halo copies
                period = model.period.copy()
                period[axis] = 0.0
                model = dataclasses.replace(model, period=period)
            self._local_model = model
            from warp_sph.cells import CellList, cell_budget, cell_choices

            # The one-rank grid's cells, so every rank bins and sums as one rank does; cuts on its planes.
            whole = CellList(
                *reach(model),
                model.support,
                model.n,
                model.dimensions,
                "cpu",
                period=model.period,
                choices=cell_choices(self.device),
                cells_per_particle=cell_budget(self.device),
            )
            self._align = (whole.cells_per_support, whole.origin)
            # A symplectic step's half-step records of the halo copies come from their owners (one more
            # exchange per step, a halo one support shallower); along a periodic cut axis a rank may hold
            # two images of one particle, which the refresh (by id) cannot tell apart, so not there.
            self.refresh = bool(getattr(cls, "refreshes_halfway", lambda scene: False)(self.scene)) and not (
                self.model.period is not None and self.model.period[axis] > 0
            )
            depth = cls.halo_depth_of(self.scene, refreshed=True) if self.refresh else cls.halo_depth_of(self.scene)
            self.slabs = decompose(self.model, self.scene, self.size, depth, whole.cells_per_support)
        s = self.slabs
        model = self._local_model
        if particles is None:
            particles = len(self._local_rows(self.model.x, np.arange(self.model.n))[0])
        capacity = int(1.25 * particles) + 256
        edges = s.edges()
        lower, upper = reach(self.model)
        lower[s.axis] = max(lower[s.axis], edges[self.rank] - s.halo) if s.period <= 0 else edges[self.rank] - s.halo
        upper[s.axis] = (
            min(upper[s.axis], edges[self.rank + 1] + s.halo) if s.period <= 0 else (edges[self.rank + 1] + s.halo)
        )
        scheme = cls(model, self.scene, self.device, capacity=capacity, bounds=(lower, upper), align=self._align)
        c = scheme.consts
        c.own_axis = s.axis
        c.own_min = float(np.float32(edges[self.rank])) if self.rank > 0 or s.period > 0 else -1.0e30
        c.own_max = float(np.float32(edges[self.rank + 1])) if self.rank < self.size - 1 or s.period > 0 else 1.0e30
        # No work on halo copies whose values no owned particle needs.
        scheme.restrict(c.own_min, c.own_max, HALO_MARGIN * self.model.support, refreshed=self.refresh)
        if self.refresh:
            scheme.halfway = self._refresh_halfway
        # Whether the exchange can move rows on the device, through scratch the scheme lends between steps.
        self._rows_on_device = scheme.idle_scratch(wp.float32, 1) is not None
        return scheme

    def _rebuild(self, particles: int):
        """A new scheme (and state) for the current cuts, holding at least ``particles``; the step count goes on."""
        steps = self.scheme.steps_taken
        self.scheme = self._new_scheme(particles)
        self.scheme.steps_taken = steps
        self.state = self.scheme.new_state()
        if getattr(self, "motion", None) is not None:
            self._attach_motion()

    def _local_rows(self, x: np.ndarray, ids: np.ndarray):
        """Of all particles (every rank's, e.g. the model's), the rows this rank holds: ``(rows, shifts)``,
        owned first, then halo images with their shift along the cut axis [m]."""
        s = self.slabs
        coord = s.wrap(x[:, s.axis].astype(np.float32))
        owner = s.owner(coord)
        rows, shifts = [np.flatnonzero(owner == self.rank)], [np.zeros(0)]
        shifts[0] = np.zeros(len(rows[0]))
        for r in range(self.size):
            mine = np.flatnonzero(owner == r)
            for target, shift, mask in s.halo_images(coord[mine], r):
                if target == self.rank:
                    rows.append(mine[mask])
                    shifts.append(np.full(int(mask.sum()), shift))
        return np.concatenate(rows), np.concatenate(shifts)

    def _upload_initial(self):
        self._upload_rows(self.model.x, self.model.v, self.model.rho, np.arange(self.model.n), None)

    def _restore(self, arrays: dict, n_active: int):
        n = n_active
        x = arrays["x"][:n]
        previous = (arrays["v_prev"][:n], arrays["rho_prev"][:n]) if "v_prev" in arrays else None
        # Balance the cuts for the particles as they are now, then take this rank's.
        s = self.slabs
        coord = s.wrap(x[:, s.axis].astype(np.float32))
        s.cuts = s.balance(s.weights_per_plane(coord, arrays["ids"][:n] < self.n_fluid))
        rows, _ = self._local_rows(x, arrays["ids"][:n])
        self._rebuild(len(rows))
        self._upload_rows(x, arrays["v"][:n], arrays["rho"][:n], arrays["ids"][:n], previous)

    def _upload_rows(self, x, v, rho, ids, previous):
        """Uploads this rank's rows (owned and halo images) of the global arrays."""
        rows, shifts = self._local_rows(x, ids)
        x_local = x[rows].astype(np.float32)
        s = self.slabs
        x_local[:, s.axis] = s.wrap(x_local[:, s.axis]) + shifts.astype(np.float32)
        prev = (previous[0][rows], previous[1][rows]) if previous is not None else None
        n = len(rows)
        self._upload({"x": x_local, "v": v[rows], "rho": rho[rows], "ids": ids[rows]}, prev, n)
        self.n_halo = n - int(np.sum(self.slabs.owner(s.wrap(x_local[:, s.axis])) == self.rank))

    def _upload(self, host: dict, previous, n: int):
        """Puts ``n`` rows of host arrays (x, v, rho, ids; the Verlet history ``previous`` or v, rho) into the
        state."""
        part = dict(host)
        if self.state.v_prev is not None:
            part["v_prev"], part["rho_prev"] = previous if previous is not None else (host["v"], host["rho"])
        self._upload_parts([part], n)

    def _upload_parts(self, parts: list, n: int, offset: int = 0):
        """Puts the rows of ``parts`` (dicts of the state's host arrays), one after another from row ``offset``,
        into the state, which then holds ``n`` particles (a larger scheme is built first if they do not fit; only
        with ``offset`` 0, since rebuilding drops the rows already held)."""
        if n > self.scheme.n:
            assert offset == 0, "rows before the offset would be lost in the rebuild"
            self._rebuild(n)
        for part in parts:
            m = len(part["ids"])
            for name, arr in self.state.arrays().items():
                dtype = np.int32 if name == "ids" else np.float32
                arr[offset : offset + m].assign(np.ascontiguousarray(part[name], dtype=dtype))
            offset += m
        self.scheme.set_active(n)

    # --- between steps -------------------------------------------------------------------------------
    def _host(self, copy: bool = True) -> dict:
        """The held particles' state arrays on the host, the cut-axis coordinate wrapped into one period;
        without ``copy``, on the CPU they are the state's own memory (read them before writing the state)."""
        n = self.scheme.n_active
        host = {name: arr.numpy()[:n] for name, arr in self.state.arrays().items()}
        if copy:
            host = {name: a.copy() for name, a in host.items()}
        s = self.slabs
        host["x"][:, s.axis] = s.wrap(host["x"][:, s.axis])
        return host

    def _exchange(self):
        start = _time.perf_counter()
        rebalance = self.steps > 0 and self.steps % REBALANCE_EVERY == 0
        if rebalance or not self._rows_on_device:
            self._exchange_on_host(rebalance)
        else:
            self._exchange_rows()
        self.exchanges += 1
        self.halo_total += self.n_halo
        self.exchange_seconds += _time.perf_counter() - start

    def _exchange_on_host(self, rebalance: bool):
        """The exchange through whole host copies of the state; at balance checks, which may move the cuts."""
        s = self.slabs
        host = self._host(copy=False)  # read into `owned` before the state is written
        mine = s.owner(host["x"][:, s.axis]) == self.rank
        owned = {k: a[mine] for k, a in host.items()}
        fluid = owned["ids"] < self.n_fluid
        if rebalance:
            mine = s.weights_per_plane(owned["x"][:, s.axis], fluid)
            # Each rank's measured seconds per unit of weight since the last check scale the weight of the
            # planes it holds, so slabs balance on cost, not on a fixed boundary weight. (Decomposition changes
            # no result, so measured, run-to-run varying cuts are safe.)
            # A window without a mark (the first, which holds the kernels' compilation, or the first after the
            # timers were reset) only sets it: unmeasured, the cuts stay where the last measurement put them.
            measured = self._compute_mark is not None  # the same on every rank
            spent = self.compute_seconds - self._compute_mark if measured else 0.0
            self._compute_mark = self.compute_seconds
            cuts = s.cuts
            if measured:
                rates = np.array(self.comm.allgather(spent / max(mine.sum(), 1e-30)))
                cost = self._allreduce(mine * rates[self.rank], "SUM")
                loads = s.loads(cost)
                if loads.max() > IMBALANCE * loads.mean():
                    cuts = s.balance(cost)
            if not np.array_equal(cuts, s.cuts):  # (a cut can only move by whole planes)
                s.cuts = cuts
                self.rebalances += 1
                owned = self._migrate(owned)
                self._rebuild(int(1.1 * len(owned["ids"])) + self.n_halo)
        # Halo copies for every rank, periodic images shifted.
        send = [[] for _ in range(self.size)]
        for target, shift, mask in s.halo_images(owned["x"][:, s.axis], self.rank):
            part = {k: a[mask] for k, a in owned.items()}
            if shift:
                part["x"] = part["x"].copy()
                part["x"][:, s.axis] += np.float32(shift)
            send[target].append(part)
        received = self.comm.alltoall([_concat(parts, owned) for parts in send])
        self._remember(send, received)
        self._check_total(len(owned["ids"]))
        parts = [owned, *[r for r in received if r is not None and len(r["ids"])]]
        n = sum(len(part["ids"]) for part in parts)
        self.n_halo = n - len(owned["ids"])
        self._upload_parts(parts, n)

    def _exchange_rows(self):
        """The exchange between balance checks: only the cut-axis coordinates come to the host; the rows to
        send are picked on the device and copied out, the owned rows are compacted on the device (through the
        scheme's idle scratch) and the received rows copied in after them. Same rows in the same order as
        :meth:`_exchange_on_host`."""
        from warp_sph.kernels import exchange as kx

        s = self.slabs
        n = self.scheme.n_active
        coord = s.wrap(self.state.x.numpy()[:n, s.axis].astype(np.float32))
        keep = np.flatnonzero(s.owner(coord) == self.rank).astype(np.int32)
        arrays = self.state.arrays()

        def take(arr: wp.array, idx: wp.array, m: int) -> wp.array:
            """Rows ``idx`` of ``arr``, in the scheme's idle scratch."""
            tmp = self.scheme.idle_scratch(arr.dtype, m)
            wp.launch(kx.take_rows, m, inputs=[arr, idx], outputs=[tmp], device=self.device)
            return tmp

        def rows_of(index: np.ndarray) -> dict:
            """The state's rows ``index`` as host arrays, the cut coordinate wrapped."""
            idx = wp.array(index, dtype=int, device=self.device)
            out = {name: take(arr, idx, len(index)).numpy().copy() for name, arr in arrays.items()}
            if len(index):
                out["x"][:, s.axis] = coord[index]
            return out

        send = [[] for _ in range(self.size)]
        for target, shift, mask in s.halo_images(coord[keep], self.rank):
            part = rows_of(keep[mask])
            if shift:
                part["x"][:, s.axis] += np.float32(shift)
            send[target].append(part)
        like = {name: _empty_rows(arr) for name, arr in arrays.items()}
        received = self.comm.alltoall([_concat(parts, like) for parts in send])
        self._remember(send, received)
        self._check_total(len(keep))
        received = [r for r in received if r is not None and len(r["ids"])]
        n_owned = len(keep)
        total = n_owned + sum(len(r["ids"]) for r in received)
        if total > self.scheme.n:  # a larger scheme first: through the host, as at a balance check
            self._upload_parts([rows_of(keep), *received], total)
        else:
            idx = wp.array(keep, dtype=int, device=self.device)
            for arr in arrays.values():
                wp.copy(arr, take(arr, idx, n_owned), count=n_owned)
            if s.period > 0:  # owned coordinates wrapped into the period, as the host path uploads them
                x = self.state.x.numpy()[:n_owned].copy()
                x[:, s.axis] = coord[keep]
                self.state.x[:n_owned].assign(x)
            self._upload_parts(received, total, offset=n_owned)
        self.n_halo = total - n_owned

    def _remember(self, send: list, received: list):
        """Keeps the ids of the halo copies just exchanged, per rank, in the order sent and received, on the
        device with room for their rows (the half-step refresh sends the same rows again, looked up there)."""

        def on_device(pid):
            if pid is None:
                return None
            ids = wp.array(pid.astype(np.int32), dtype=int, device=self.device)
            return ids, wp.empty(len(pid), dtype=int, device=self.device)

        self._sent = [on_device(np.concatenate([p["ids"] for p in parts])) if parts else None for parts in send]
        self._got = [on_device(r["ids"]) if r is not None and len(r["ids"]) else None for r in received]
        self._sent_rec = self._got_rec = None  # the refresh's buffers, made at its first call for these ids

    def _refresh_halfway(self, rec, ids: wp.array):
        """The half-step records (``rec``, in the order of ``ids``) of every halo copy, replaced by its owner's:
        each rank sends the records of the rows it sent at the step's exchange. Only an owned particle's first
        rates evaluation is then needed (``Wcsph.restrict``), and the halo is one support shallower. The rows
        are found on the device through an id -> row map, so only the records sent cross to the host."""
        from warp_sph.kernels import exchange as kx

        start = _time.perf_counter()
        d = self.device
        if self._row is None:
            self._row = wp.empty(self.model.n, dtype=int, device=d)
            self._missing = wp.zeros(1, dtype=int, device=d)
        self._row.fill_(-1)
        self._missing.zero_()
        wp.launch(kx.index_rows, self.scheme.n_active, inputs=[ids], outputs=[self._row], device=d)
        for pid, rows in filter(None, self._sent + self._got):
            wp.launch(kx.rows_of_ids, len(pid), inputs=[self._row, pid], outputs=[rows, self._missing], device=d)
        if int(self._missing.numpy()[0]):
            raise RuntimeError(f"rank {self.rank}: a halo particle of the step's exchange is not held")
        fields = (rec.x_rho, rec.v_p)
        if self._sent_rec is None:  # send and receive buffers, once per exchange: no allocation per step

            def buffers(held):
                return [
                    None if h is None else [wp.empty(len(h[0]), dtype=f.dtype, device=d) for f in fields] for h in held
                ]

            self._sent_rec, self._got_rec = buffers(self._sent), buffers(self._got)
        for sent, bufs in zip(self._sent, self._sent_rec, strict=True):
            if sent is None:
                continue
            for src, buf in zip(fields, bufs, strict=True):
                wp.launch(kx.take_rows, len(buf), inputs=[src, sent[1]], outputs=[buf], device=d)
        send = [None if bufs is None else [b.numpy() for b in bufs] for bufs in self._sent_rec]
        for got, bufs, part in zip(self._got, self._got_rec, self.comm.alltoall(send), strict=True):
            if got is None:
                continue
            for dst, buf, values in zip(fields, bufs, part, strict=True):
                buf.assign(values)
                wp.launch(kx.put_rows, len(buf), inputs=[buf, got[1]], outputs=[dst], device=d)
        self.exchange_seconds += _time.perf_counter() - start

    def _check_total(self, owned: int):
        """Every particle is owned by exactly one rank, or the step moved one farther than the halo."""
        s = self.slabs
        total = self.comm.allreduce(owned, op=_op("SUM"))
        expected = self.model.n - len(self.escaped)
        if total != expected:
            from warp_sph.simulation import SimulationError

            raise SimulationError(
                f"particles lost between ranks at t = {self.time:.6g} s, step {self.steps}: {total} owned, "
                f"{expected} expected; a particle moved farther than the halo ({s.halo:g} m) in one step "
                "(the flow is blowing up: lower solver.cfl)"
            )

    def reset_timers(self):
        """Zeroes the exchange and compute timers (benchmarks: after the warm-up steps)."""
        self.exchange_seconds = self.compute_seconds = 0.0
        self._compute_mark = None

    def _migrate(self, owned: dict) -> dict:
        """Sends owned particles to their owners under new cuts; returns this rank's owned particles."""
        dest = self.slabs.owner(owned["x"][:, self.slabs.axis])
        send = [{k: a[dest == r] for k, a in owned.items()} for r in range(self.size)]
        return _concat(self.comm.alltoall(send), owned)

    def step(self, max_dt: float = math.inf) -> float:
        start = _time.perf_counter()
        exchange = self.exchange_seconds
        dt = super().step(max_dt)
        self.compute_seconds += _time.perf_counter() - start - (self.exchange_seconds - exchange)
        return dt

    def _allreduce(self, values: np.ndarray, op: str) -> np.ndarray:
        """Element-wise reduction of a NumPy array over the ranks (``op``: SUM, MIN, MAX)."""
        out = np.empty_like(values)
        self.comm.Allreduce(np.ascontiguousarray(values), out, op=_op(op))
        return out

    def _stable_dt(self) -> float:
        local = self.scheme.stable_dt()  # reads the device: the step's own work ends here
        start = _time.perf_counter()
        dt = self.comm.allreduce(local, op=_op("MIN"))
        self.exchange_seconds += _time.perf_counter() - start  # waiting for the slowest rank counts as exchange
        return dt

    # --- checks --------------------------------------------------------------------------------------
    def _check_counts(self) -> tuple:
        bad, first_bad, out, first_out, speed, compressed = self.scheme.check(self.state)
        big = self.n_fluid
        counts = self._allreduce(np.array([bad, out, compressed], np.int64), "SUM")
        firsts = self._allreduce(
            np.array([first_bad if first_bad >= 0 else big, first_out if first_out >= 0 else big], np.int64), "MIN"
        )
        speed = self.comm.allreduce(speed, op=_op("MAX"))
        first = [int(f) if f < big else -1 for f in firsts]
        return int(counts[0]), first[0], int(counts[1]), first[1], speed, int(counts[2])

    def _nonfinite_ids(self) -> list:
        return sorted(set(sum(self.comm.allgather(super()._nonfinite_ids()), [])))

    def _owned_rows(self, x: np.ndarray) -> np.ndarray:
        s = self.slabs
        return s.owner(s.wrap(x[:, s.axis].astype(np.float32))) == self.rank

    def _gathered_by_id(self, ids, *arrays) -> tuple:
        parts = self.comm.allgather((ids, *arrays))
        joined = [np.concatenate([p[k] for p in parts]) for k in range(len(parts[0]))]
        return super()._gathered_by_id(*joined)

    # --- reading (collective; rank 0 gets the data) ----------------------------------------------------
    def _gather_owned(self, names, keep=None) -> dict | None:
        """Rank 0: the named state arrays of every rank's owned particles (and ``keep(ids)`` of them), by id."""
        host = self._host()
        sel = self._owned_rows(host["x"])
        if keep is not None:
            sel &= keep(host["ids"])
        parts = self.comm.gather({k: host[k][sel] for k in names}, root=0)
        if not self.is_root:
            return None
        out = {k: np.concatenate([p[k] for p in parts]) for k in names}
        order = np.argsort(out["ids"], kind="stable")
        return {k: a[order] for k, a in out.items()}

    def _arrays(self, fluid: bool):
        n_f = self.n_fluid
        got = self._gather_owned(("x", "v", "rho", "ids"), (lambda i: i < n_f) if fluid else (lambda i: i >= n_f))
        if got is None:
            return None
        d = self.model.dimensions
        return {
            "position": got["x"][:, :d],
            "velocity": got["v"][:, :d],
            "density": got["rho"],
            "pressure": self.scheme.pressure(got["rho"]),
        }

    def wall_forces(self) -> tuple:
        # After a step the halo copies far from the slab carry values no owned particle needed; the wall
        # forces pair owned walls with them, so fresh copies first.
        self._exchange()
        force = self.scheme.boundary_forces(self.state)
        host = self._host()
        ids = host["ids"]
        sel = self._owned_rows(host["x"]) & (ids >= self.n_fluid)
        parts = self.comm.gather((ids[sel], force[ids[sel] - self.n_fluid], host["x"][sel]), root=0)
        if not self.is_root:
            return None, None
        f, x = np.zeros((self.n_boundary, 3)), np.zeros((self.n_boundary, 3))
        for b, fb, xb in parts:
            f[b - self.n_fluid], x[b - self.n_fluid] = fb, xb
        return f, x

    def checkpoint_arrays(self) -> tuple:
        names = tuple(self.state.arrays())
        got = self._gather_owned(names)
        n_active = self.model.n - len(self.escaped)
        if got is None:
            return None, n_active
        # The escaped particles' last states follow the active ones, as a one-rank checkpoint has them.
        d = self.model.dimensions
        esc = np.array(self.escaped, dtype=np.float64).reshape(len(self.escaped), 3 + 2 * d)
        tail = {"ids": esc[:, 1].astype(np.int32), "x": np.zeros((len(esc), 3), np.float32)}
        tail["v"] = np.zeros((len(esc), 3), np.float32)
        tail["x"][:, :d], tail["v"][:, :d] = esc[:, 2 : 2 + d], esc[:, 2 + d : 2 + 2 * d]
        tail["rho"] = esc[:, -1].astype(np.float32)
        if "v_prev" in names:
            tail["v_prev"], tail["rho_prev"] = tail["v"], tail["rho"]
        return {k: np.concatenate([got[k], tail[k].astype(got[k].dtype)]) for k in names}, n_active

    # --- reporting -----------------------------------------------------------------------------------
    @property
    def device_bytes(self) -> int:
        return self.comm.allreduce(super().device_bytes, op=_op("SUM"))

    def parallel_stats(self) -> dict:
        """Per-rank numbers of the decomposition (collective): halo size, exchange and compute time, load."""
        mine = (self.halo_total / max(self.exchanges, 1), self.exchange_seconds, self.compute_seconds)
        rows = self.comm.allgather(mine)
        compute = np.array([r[2] for r in rows])
        return {
            "ranks": self.size,
            "cut_axis": "xyz"[self.slabs.axis],
            "cuts": [float(c) for c in self.slabs.cuts],
            "rebalances": self.rebalances,
            "halo_particles_per_rank": [round(r[0], 1) for r in rows],
            "exchange_seconds_per_rank": [round(r[1], 3) for r in rows],
            "compute_seconds_per_rank": [round(r[2], 3) for r in rows],
            "load_imbalance": float(compute.max() / compute.mean()) if compute.mean() > 0 else 1.0,
        }

    def summary(self) -> dict:
        return dict(super().summary(), **self.parallel_stats())


def _empty_rows(arr: wp.array) -> np.ndarray:
    """No rows of a state array, as the host holds them (float32 (0, 3) vectors, int32 ids, float32 scalars)."""
    if arr.dtype == wp.vec3:
        return np.zeros((0, 3), np.float32)
    return np.zeros(0, np.int32 if arr.dtype == wp.int32 else np.float32)


def _concat(parts: list, like: dict) -> dict | None:
    """Row-wise concatenation of dicts of arrays (None for no parts; empty arrays shaped like ``like``'s)."""
    parts = [p for p in parts if p is not None]
    if not parts:
        return {k: a[:0] for k, a in like.items()}
    return {k: np.concatenate([p[k] for p in parts]) for k in like}
