geosem_auto_module(stereo DEPS geosem::core ${OpenCV_LIBS} TBB::tbb TEST_DEPS geosem::io geosem::eval geosem::synth)
