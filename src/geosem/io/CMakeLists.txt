geosem_auto_module(io DEPS geosem::core PNG::PNG ZLIB::ZLIB nlohmann_json::nlohmann_json TEST_DEPS opencv_core opencv_imgcodecs)
