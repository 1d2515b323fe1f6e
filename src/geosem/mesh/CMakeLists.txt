geosem_auto_module(mesh DEPS geosem::map geosem::io TBB::tbb TEST_DEPS geosem::integrate geosem::testing_scenes)
