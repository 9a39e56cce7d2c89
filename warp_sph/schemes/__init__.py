"""Time-stepping schemes. A scheme owns its device scratch and advances a :class:`~warp_sph.state.State`;
:mod:`warp_sph.registry` maps ``solver.scheme`` names to them (see ``docs/architecture.md``)."""
