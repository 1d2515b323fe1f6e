# integrate/: projective semantic TSDF integration. Tests use the analytic scenes of testing/; the
# synthetic-garden test needs synth/ too (added before this module when present).
set(integrate_test_deps geosem::testing_scenes geosem::io geosem::mesh geosem::eval nanoflann::nanoflann)
if(TARGET geosem_synth)
  list(APPEND integrate_test_deps geosem::synth)
endif()
geosem_auto_module(integrate DEPS geosem::map TBB::tbb TEST_DEPS ${integrate_test_deps})
# The scalar and the AVX2 voxel updates must round identically: no fused multiply-adds, whatever
# -march the build uses (GEOSEM_NATIVE).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(geosem_integrate PRIVATE -ffp-contract=off)
endif()
