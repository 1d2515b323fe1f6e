# testing/: support code for tests and benchmarks only. Nothing here is linked by a module library
# or by the geosem app; the top CMakeLists adds this folder only with GEOSEM_BUILD_TESTS or
# GEOSEM_BUILD_BENCHMARKS.
#   geosem::testing_scenes  AnalyticScene (analytic_scene.h): exact depth, labels and signed distances
geosem_module(testing_scenes SOURCES analytic_scene.cc DEPS geosem::core)
