# A 2D dam break whose surge a low obstacle throws against the lid of a closed tank: the wall-holding case.
# Water column 0.2 x 0.2 m at the left of a tank 0.8 m long and 0.3 m high; a step 0.05 m high at x = 0.5 m turns
# the surge (about 2 sqrt(g 0.2) = 2.8 m/s) upward into the lid, then the water falls back. No fluid particle may
# cross a wall: `escaped` in run.json stays 0 with every solver.boundary_model.
name: dam_break_lid_2d
dimensions: 2
particle_spacing: 0.005           # dp [m]
domain: {min: [0.0, 0.0], max: [0.8, 0.3]}
gravity: [0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  smoothing_ratio: 1.3
  sound_speed: auto               # 10 x the surge 2 sqrt(g 0.2) = 28 m/s (Mach 0.1)
  density_diffusion: 0.1
  artificial_viscosity: 0.01
  cfl: 0.2
fluid_blocks:
  - {min: [0.0, 0.0], max: [0.2, 0.2]}
boundaries:
  - {type: tank, min: [0.0, 0.0], max: [0.8, 0.3], open_top: false}
  - {type: box, min: [0.5, 0.0], max: [0.54, 0.05], name: step}
time: {end: 1.0}
output: {directory: out/dam_break_lid_2d, fps: 20, formats: [vtk]}
probes:
  - {type: front, axis: x}
  - {type: kinetic_energy}
