# A mixer: a paddle from a mesh (scenes/meshes/paddle.stl, two crossed blades on a shaft) turning at half a
# revolution per second in a square tank of water 0.25 m deep. The paddle's particles are sampled from the
# mesh and move with it (boundaries[1].motion); the force probe gives the torque the water resists with.
name: mixer_3d
dimensions: 3
particle_spacing: 0.01            # dp [m]
domain: {min: [0.0, 0.0, 0.0], max: [0.5, 0.5, 0.5]}
gravity: [0.0, 0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  expected_max_speed: 2.2         # the blade tips: 0.12 m x pi rad/s = 0.38 m/s, below the free-surface surge
fluid_blocks:
  - {min: [0.0, 0.0, 0.0], max: [0.5, 0.5, 0.25]}
boundaries:
  - {type: tank, name: tank, min: [0.0, 0.0, 0.0], max: [0.5, 0.5, 0.5], open_top: true}
  - type: mesh
    name: paddle
    file: meshes/paddle.stl
    translate: [0.25, 0.25, 0.02]
    motion: {type: rotate, centre: [0.25, 0.25, 0.0], axis: [0.0, 0.0, 1.0], angular_velocity: 180.0}
time: {end: 2.0}
output: {directory: out/mixer_3d, fps: 20, formats: [vtk, usd]}
probes:
  - {type: force, body: paddle, about: [0.25, 0.25, 0.0]}
  - {type: kinetic_energy}
