geosem_auto_module(maptools DEPS geosem::mesh geosem::eval geosem::map TBB::tbb TEST_DEPS geosem::integrate geosem::testing_scenes)
