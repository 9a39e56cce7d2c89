# Hydrostatic tank (after Adami, Hu & Adams 2012): still water of depth H = 0.4 m in a tank 0.4 m wide.
# Expected pressure p(y) = rho0 g (H - y); the particles must stay at rest and out of the walls.
# `python -m warp_sph validate hydrostatic_2d` checks the three probes below against it.
name: hydrostatic_2d
dimensions: 2
particle_spacing: 0.01            # dp = H / 40 [m]
domain: {min: [0.0, 0.0], max: [0.4, 0.8]}
gravity: [0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  # h = 2 dp and Adami walls (pressure extrapolated with its hydrostatic part): at h = 1.3 dp the SPH
  # pressure gradient's lattice error shows as a pressure excess growing with depth (2.2 % of rho0 g H
  # at the deepest probe with dynamic boundary particles).
  smoothing_ratio: 2.0
  boundary_model: adami
  sound_speed: auto               # 10 sqrt(g H) = 19.8 m/s
  expected_max_speed: 1.9809089   # sqrt(g H) [m/s]: still water does not surge
fluid_blocks:
  - {min: [0.0, 0.0], max: [0.4, 0.4]}
boundaries:
  - {type: tank, min: [0.0, 0.0], max: [0.4, 0.8], open_top: true}
time: {end: 2.0}
output: {directory: out/hydrostatic_2d, fps: 10, formats: [vtk]}
probes:
  - {type: pressure, point: [0.2, 0.1], name: p_quarter}        # y = H/4
  - {type: pressure, point: [0.2, 0.2], name: p_half}           # y = H/2
  - {type: pressure, point: [0.2, 0.3], name: p_three_quarters} # y = 3H/4
  - {type: max_velocity}
  - {type: kinetic_energy}
