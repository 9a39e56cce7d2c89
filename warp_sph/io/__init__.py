"""Exporters: VTK (``.vtp`` + ``.pvd``) and USD frames, and the output directory that holds them."""
