# filter/: per-pixel depth filters applied before fusion (sky, depth discontinuities, erosion).
geosem_auto_module(filter DEPS geosem::core)
