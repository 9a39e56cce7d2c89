# The dam_break_3d scene with its box obstacle read from an STL mesh (scenes/meshes/make_meshes.py writes it):
# sampled on the lattice of its bounding box, it gives the particles of the box primitive.
# SPHERIC Test 2 (Kleefsman et al. 2005, J. Comput. Phys. 206, 363-393): a 3D dam break hitting a box.
# Tank 3.22 x 1.0 x 1.0 m (x along, y across, z up); water column x in [1.992, 3.22], 0.55 m high;
# box obstacle 0.161 x 0.403 x 0.161 m. dp = 0.04 m is coarse enough for a laptop CPU (about 10k fluid
# particles); the benchmark case of DualSPHysics is dp = 0.006 m (about 5 M particles).
name: dam_break_3d_mesh
dimensions: 3
particle_spacing: 0.04            # dp [m]
domain: {min: [0.0, 0.0, 0.0], max: [3.22, 1.0, 1.0]}
gravity: [0.0, 0.0, -9.81]
material: {density: 1000.0, viscosity: 1.0e-6}
solver:
  kernel: wendland_c2
  smoothing_ratio: 1.3
  sound_speed: auto               # 10 x the surge 2 sqrt(g 0.55) = 46.5 m/s (Mach 0.1)
  density_diffusion: 0.1
  artificial_viscosity: 0.01
  cfl: 0.2
fluid_blocks:
  - {min: [1.992, 0.0, 0.0], max: [3.22, 1.0, 0.55]}
boundaries:
  - {type: tank, min: [0.0, 0.0, 0.0], max: [3.22, 1.0, 1.0], open_top: false}
  - {type: mesh, file: meshes/spheric2_box.stl, name: box}
time: {end: 1.5}
output: {directory: out/dam_break_3d_mesh, fps: 20, formats: [vtk, usd], probe_fps: 1000}
# SPHERIC Test 2's gauges (Kleefsman et al. 2005), sampled at 1 kHz as in the experiment: water heights H1-H4
# on the tank's centre line and the pressure sensors P1 (z = 0.021 m) and P3 (z = 0.101 m) on the box's face
# towards the water (outward normal +x), read h off the face and averaged over 5 ms (the acoustic noise of
# weakly-compressible SPH has periods of about h / c0 = 1 ms; the raw series is written as P1_raw, P3_raw).
probes:
  - {type: height, position: [0.496, 0.5, 0.0], name: H1}
  - {type: height, position: [0.992, 0.5, 0.0], name: H2}
  - {type: height, position: [1.488, 0.5, 0.0], name: H3}
  - {type: height, position: [2.638, 0.5, 0.0], name: H4}
  - {type: height, position: [0.496, 0.5, 0.0], mode: wetted, name: H1_wetted}
  - {type: height, position: [0.992, 0.5, 0.0], mode: wetted, name: H2_wetted}
  - {type: height, position: [1.488, 0.5, 0.0], mode: wetted, name: H3_wetted}
  - {type: height, position: [2.638, 0.5, 0.0], mode: wetted, name: H4_wetted}
  - {type: pressure, point: [0.8245, 0.5, 0.021], normal: [1.0, 0.0, 0.0], name: P1,
     filter: {type: moving_average, window: 0.005}}
  - {type: pressure, point: [0.8245, 0.5, 0.101], normal: [1.0, 0.0, 0.0], name: P3,
     filter: {type: moving_average, window: 0.005}}
