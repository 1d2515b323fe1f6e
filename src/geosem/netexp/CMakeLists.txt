# netexp/: the network experiments (Tables 2 and 3 and Fig. 4 with the baselines; docs/baselines.md).
# LibTorch-free itself: trains and predicts through net/'s public headers.
if(NOT GEOSEM_WITH_TORCH)
  return()
endif()
geosem_auto_module(netexp DEPS geosem::net geosem::eval geosem::io nlohmann_json::nlohmann_json TEST_DEPS geosem::synth)
if(TARGET test_netexp_tables_2d)
  set_tests_properties(netexp/tables_2d PROPERTIES TIMEOUT 300)
endif()
