"""What a long run says while it runs: frame, simulated time, particles, step rate and ETA (the run and
``validate`` print the same line), and a notice while Warp compiles kernels on a machine's first run."""

import os
import sys
import threading
import time


def sig(x: float) -> str:
    """A rate with three significant digits (0.49 stays 0.49, 12345 becomes 1.23e+04)."""
    return f"{x:.3g}"


def hms(seconds: float) -> str:
    """``HH:MM:SS`` of a duration, ``--:--:--`` when unknown."""
    return time.strftime("%H:%M:%S", time.gmtime(seconds)) if seconds == seconds else "--:--:--"


class Progress:
    """Prints frame, simulated time, particles, step rate and ETA, at most about once a second.

    Args:
        sim: The simulation.
        end: Simulated time the run goes to [s].
        n_frames: Frames the run writes after frame 0 (or samples, for ``validate``).
        quiet: Print nothing.
        stream: Where to print.
        label: The word before the count (``frame`` for a run, ``sample`` for ``validate``).
    """

    def __init__(self, sim, end: float, n_frames: int, quiet: bool, stream=None, label: str = "frame"):
        self.sim, self.end, self.n_frames, self.quiet = sim, end, n_frames, quiet
        self.stream = stream or sys.stdout
        self.label = label
        self.start = time.perf_counter()
        self.start_time = sim.time  # a resumed run's ETA counts from where it resumed
        self.start_steps = sim.steps
        self.last_print = -1e9

    @staticmethod
    def extra(sim) -> str:
        """The scheme's own numbers (e.g. iterations per step), if any."""
        stats = sim.scheme.stats()
        return "".join(f"  {k} {v:.3g}" if isinstance(v, float) else f"  {k} {v}" for k, v in stats.items())

    def __call__(self, sim, frame: int):
        now = time.perf_counter()
        if self.quiet or (now - self.last_print < 1.0 and frame < self.n_frames):
            return
        self.last_print = now
        elapsed = now - self.start
        rate = (sim.steps - self.start_steps) / elapsed if elapsed > 0 else 0.0
        span = self.end - self.start_time
        frac = (sim.time - self.start_time) / span if span > 0 else 1.0
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        n = sim.n_fluid + sim.n_boundary - len(sim.escaped)
        escaped = f"  escaped {len(sim.escaped)}" if sim.escaped else ""
        print(
            f"{self.label} {frame:4d}/{self.n_frames}  t = {sim.time:.4f}/{self.end:g} s  particles {n}  "
            f"steps {sim.steps} ({sig(rate)}/s)  ETA {hms(eta)}{escaped}{self.extra(sim)}",
            file=self.stream,
            flush=True,
        )


class CompileNotice:
    """Says so while Warp compiles kernels (a machine's first run; later runs load them from Warp's kernel
    cache), and how long it took: a first run is not silent for the minute its compile can take.

    It watches the kernel cache for new entries from a background thread, so it costs the run nothing.

    Args:
        device: The device the kernels are built for (for the message).
        quiet: Print nothing.
        stream: Where to print.
    """

    POLL = 0.5  # [s] between two looks at the cache
    SETTLED = 20.0  # [s] without a new entry after which the compile is reported done (building particles between
    # two modules' compiles can take seconds: a shorter wait splits one compile into several reports)

    def __init__(self, device, quiet: bool = False, stream=None):
        self.device, self.quiet = device, quiet
        self.stream = stream or sys.stdout
        self.compiled = 0
        self._stop = threading.Event()
        self._thread = None
        self._started = self._last_new = None  # perf_counter of the first and the latest new cache entry
        self._announced = False

    def _entries(self):
        try:
            return set(os.listdir(self.cache))
        except OSError:
            return set()

    def __enter__(self):
        import warp as wp

        self.cache = wp.config.kernel_cache_dir
        if self.quiet or not self.cache:
            return self
        self._seen = self._entries()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return self

    def _watch(self):
        while not self._stop.wait(self.POLL):
            new = {e for e in self._entries() - self._seen if e.startswith("wp_")}
            now = time.perf_counter()
            if new:
                self._seen |= new
                self.compiled += len(new)
                self._last_new = now
                if self._started is None:
                    self._started = now - self.POLL
                if not self._announced:  # once per run
                    self._announced = True
                    print(
                        f"compiling Warp kernels for {self.device} (a machine's first run only; cached in "
                        f"{self.cache}) ...",
                        file=self.stream,
                        flush=True,
                    )
            elif self._started is not None and now - self._last_new > self.SETTLED:
                self._report()

    def _report(self):
        seconds = self._last_new - self._started
        print(f"kernels compiled: {self.compiled} modules in {seconds:.0f} s", file=self.stream, flush=True)
        self._started, self.compiled = None, 0

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            if self._started is not None:
                self._report()
        return False
