# DualSPHysics' example case CaseDambreak, with its settings, as the CPU throughput case of the benchmarks:
# a tank 1.6 x 0.67 x 0.4 m open at the top, water 0.4 x 0.67 x 0.3 m against the wall at x = 0, and a
# square column 0.12 x 0.12 x 0.45 m standing at (0.9, 0.24, 0) in the path of the surge.
name: case_dambreak_3d
dimensions: 3
particle_spacing: 0.0085          # dp [m], DualSPHysics' value
domain: {min: [0.0, 0.0, 0.0], max: [1.6, 0.67, 0.8]}
gravity: [0.0, 0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: cubic_spline
  smoothing_ratio: 1.7320508      # h = sqrt(3) dp
  sound_speed: 34.3               # DualSPHysics' c0 for this case [m/s]
  density_diffusion: 0.0          # none, as in the case
  artificial_viscosity: 0.1
  integrator: verlet
  cfl: 0.2
fluid_blocks:
  - {min: [0.0, 0.0, 0.0], max: [0.4, 0.67, 0.3]}
boundaries:
  - {type: tank, min: [0.0, 0.0, 0.0], max: [1.6, 0.67, 0.4], open_top: true}
  - {type: box, min: [0.9, 0.24, 0.0], max: [1.02, 0.36, 0.45]}
time: {end: 1.5}
output: {directory: out/case_dambreak_3d, fps: 20, formats: [vtk]}
