"""warp_sph: weakly-compressible SPH fluids in NVIDIA Warp."""
