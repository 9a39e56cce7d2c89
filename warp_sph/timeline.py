"""Landing a run's steps on its frame and sample times: the host loop and the device clock share these."""


def before(time: float, t: float) -> bool:
    """Whether ``time`` [s] is still short of ``t`` [s] (a relative tolerance, so float round-off never leaves a
    sliver step)."""
    return time < t * (1.0 - 1e-12) - 1e-15


def step_towards(time: float, dt: float, t: float) -> float:
    """The step [s] from ``time`` towards ``t`` with stable step ``dt``: dt, shortened to land on ``t``; a
    remainder a little over one step is split evenly, to avoid a tiny last step. The device clock evaluates the
    same expression (``kernels.clock.step_to``)."""
    remaining = t - time
    limit = remaining if remaining <= dt else min(dt, max(0.5 * remaining, remaining - dt))
    return min(dt, limit)
