# A tank of water at rest (after Adami, Hu & Adams 2012): the hydrostatic pressure p = rho0 g (H - y)
# must hold and the particles must stay still.
name: still_water_2d
dimensions: 2
particle_spacing: 0.01            # dp [m]
domain: {min: [0.0, 0.0], max: [1.0, 1.0]}
gravity: [0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  smoothing_ratio: 1.3
  sound_speed: auto               # 10 sqrt(g H) = 24.8 m/s
  expected_max_speed: 2.4761361   # sqrt(g H) [m/s]: still water does not surge
  density_diffusion: 0.1
  artificial_viscosity: 0.01
  cfl: 0.2
fluid_blocks:
  - {min: [0.0, 0.0], max: [1.0, 0.625]}
boundaries:
  - {type: tank, min: [0.0, 0.0], max: [1.0, 1.0], open_top: true}
time: {end: 2.0}
output: {directory: out/still_water_2d, fps: 10, formats: [vtk, usd]}
