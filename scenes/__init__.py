"""The shipped scenes, installed as package data (``warp_sph.scenes``) so `validate` works from any directory."""
