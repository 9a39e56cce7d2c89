# Poiseuille flow between plates at y = 0 and y = L, driven by a body force F along x, periodic in x
# (Morris, Fox & Zhu 1997). Steady v_x(y) = F / (2 nu) y (L - y), maximum v0 = F L^2 / (8 nu) = 2.5e-5 m/s.
name: poiseuille_2d
dimensions: 2
particle_spacing: 5.0e-5          # dp = L / 20 [m]
periodic: [x]
domain: {min: [0.0, 0.0], max: [5.0e-4, 1.0e-3]}
body_force: [2.0e-4, 0.0]         # F [m/s^2]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  viscosity_model: laminar
  sound_speed: 2.5e-4             # 10 v0 [m/s]
  density_diffusion: 0.1
# Dynamic boundary particles hold the fluid still at their own positions, so the plates' first particle
# layers lie on the walls y = 0 and y = L (as DualSPHysics' GenCase places them) and the fluid fills
# [dp/2, L - dp/2]: 19 particle rows at y = dp ... L - dp.
fluid_blocks:
  - {min: [0.0, 2.5e-5], max: [5.0e-4, 9.75e-4]}
boundaries:                       # the plates, three layers each, centred on y = 0, -dp, -2dp and L, L + dp, L + 2dp
  - {type: box, min: [0.0, -1.25e-4], max: [5.0e-4, 2.5e-5]}
  - {type: box, min: [0.0, 9.75e-4], max: [5.0e-4, 1.125e-3]}
time: {end: 1.0}
output: {directory: out/poiseuille_2d, fps: 10, formats: [vtk]}
