# Piston wave maker: a flume of still water d = 0.3 m deep, a piston at x = 0 moving sinusoidally with
# period T = 1 s and stroke S = 0.0231 m, and a damping zone over its last 1.5 m that absorbs the waves.
# First-order wave-maker theory (Dean & Dalrymple): omega^2 = g k tanh(k d) gives k = 4.576 1/m
# (wavelength L = 1.373 m, k d = 1.373), and H / S = 2 (cosh 2kd - 1) / (sinh 2kd + 2kd) = 1.299, so the waves
# are H = 0.030 m high. The height probes sit 2, 2.5 and 3 wavelengths from the piston. At dp = 0.01 m a wave
# is 3 particles high: the theory's comparison needs dp <= H / 10 = 0.003 m (about 2e5 particles), a GPU run.
name: wavemaker_2d
dimensions: 2
particle_spacing: 0.01            # dp [m]
domain: {min: [-0.06, 0.0], max: [6.04, 1.0]}
gravity: [0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  # h = 2 dp: at the default h = 1.3 dp (about 21 neighbours) the waves ran 6 % fast and lost 13 % of their
  # height per wavelength at 3-4 particles per wave height, with a quarter of alpha or no delta alike; at
  # h = 2 dp they come within 4-6 % of theory's height and 1 % of its wavelength (docs/validation.md).
  # Adami walls: dynamic walls at h = 2 dp let a fluid particle out of the domain at 0.15 s.
  smoothing_ratio: 2.0
  boundary_model: adami
  expected_max_speed: 1.7155      # sqrt(g d): the waves' orbital speeds are far below it
fluid_blocks:
  - {min: [0.0, 0.0], max: [6.0, 0.3]}
boundaries:
  - {type: box, name: floor, min: [-0.06, -0.04], max: [6.04, 0.0]}
  - {type: box, name: end_wall, min: [6.0, 0.0], max: [6.04, 0.6]}
  - type: box
    name: piston
    min: [-0.04, 0.0]
    max: [0.0, 0.6]
    motion: {type: sinusoid, axis: [1.0, 0.0], amplitude: 0.011548, period: 1.0}
damping:
  - {min: [4.5, 0.0], max: [6.0, 1.0], axis: x, towards: max, strength: 20.0}
time: {end: 10.0}
output: {directory: out/wavemaker_2d, fps: 20, formats: [vtk], probe_fps: 100}
probes:
  - {type: height, position: [2.746, 0.0], name: H_2L}
  - {type: height, position: [3.432, 0.0], name: H_2_5L}
  - {type: height, position: [4.119, 0.0], name: H_3L}
  - {type: force, body: piston}
