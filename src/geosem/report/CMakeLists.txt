geosem_auto_module(report DEPS geosem::maptools geosem::eval geosem::stereo geosem::io nlohmann_json::nlohmann_json)
