# Collapse of a water column on a dry floor: Martin & Moyce (1952), Phil. Trans. R. Soc. A 244, 312-324.
# Column width a = 2.25 in = 0.05715 m, height 2a; the tank is 7a long so the surge front travels 6a
# before it meets the far wall (the experiment's data end at 4.1 a).
name: dam_break_2d
dimensions: 2
particle_spacing: 0.00142875      # dp = a / 40 [m]
domain: {min: [0.0, 0.0], max: [0.40005, 0.3]}
gravity: [0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  smoothing_ratio: 1.3            # h / dp
  sound_speed: auto               # 10 x the surge 2 sqrt(g 2a) = 21.2 m/s (Mach 0.1)
  density_diffusion: 0.1
  artificial_viscosity: 0.01
  viscosity_model: artificial
  cfl: 0.2
fluid_blocks:
  - {min: [0.0, 0.0], max: [0.05715, 0.1143], velocity: [0.0, 0.0]}
boundaries:
  - {type: tank, min: [0.0, 0.0], max: [0.40005, 0.3], open_top: true}
time: {end: 0.4}                  # [s]; T = t sqrt(2 g / a) = 7.4
output: {directory: out/dam_break_2d, fps: 50, formats: [vtk, usd]}
# The surge front (Martin & Moyce's z) and the residual column height at the back wall (their h).
probes:
  - {type: front, axis: x}
  - {type: height, position: [0.003, 0.0], name: height_back_wall}   # 2 dp from the wall: the fluid's volume
    # fraction, 1 inside, falls to 1/2 at the wall itself
  - {type: kinetic_energy}
