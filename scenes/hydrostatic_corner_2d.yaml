# Hydrostatic tank with a sharp corner in its bed (after English et al. 2022, Comp. Part. Mech. 9:1-15): still
# water of depth H = 0.4 m in a tank 0.4 m wide whose right half has a step 0.1 m high, so the water wraps a
# convex corner at (0.2, 0.1) and fills a concave one at its foot. Expected pressure p(y) = rho0 g (H - y)
# everywhere, the corners included; the particles must stay at rest and out of the walls.
# `python -m warp_sph validate hydrostatic_corner_2d` checks the probes below against it.
name: hydrostatic_corner_2d
dimensions: 2
particle_spacing: 0.01            # dp = H / 40 [m]
domain: {min: [0.0, 0.0], max: [0.4, 0.8]}
gravity: [0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  smoothing_ratio: 2.0
  boundary_model: mdbc            # wall densities from ghost nodes mirrored through the faces and the corner
  sound_speed: auto               # 10 sqrt(g H) = 19.8 m/s
  expected_max_speed: 1.9809089   # sqrt(g H) [m/s]: still water does not surge
fluid_blocks:
  - {min: [0.0, 0.0], max: [0.2, 0.4]}
  - {min: [0.2, 0.1], max: [0.4, 0.4]}
boundaries:
  - {type: tank, min: [0.0, 0.0], max: [0.4, 0.8], open_top: true}
  - {type: box, min: [0.2, 0.0], max: [0.4, 0.1], name: step}
time: {end: 2.0}
output: {directory: out/hydrostatic_corner_2d, fps: 10, formats: [vtk]}
probes:
  - {type: pressure, point: [0.18, 0.12], name: p_corner}       # 2 dp off the convex corner, diagonally
  - {type: pressure, point: [0.18, 0.05], name: p_step_side}    # 2 dp from the step's side
  - {type: pressure, point: [0.25, 0.12], name: p_step_top}     # 2 dp above the step's top
  - {type: pressure, point: [0.18, 0.02], name: p_foot}         # in the concave corner at the step's foot
  - {type: pressure, point: [0.1, 0.2], name: p_mid}            # in the water away from the walls
  - {type: force, body: step}                                  # the water's push on the step
  - {type: max_velocity}
  - {type: kinetic_energy}
