geosem_auto_module(eval DEPS geosem::io opencv_core opencv_imgproc nanoflann::nanoflann TBB::tbb nlohmann_json::nlohmann_json embree TEST_DEPS geosem::synth)
