# mapexp/: the paper's 3D mapping experiments (Tables 4 and 5, Fig. 5, the sweep, the timings;
# docs/pipeline.md "Experiments"), over pipeline::Perception and SemanticMapper.
geosem_auto_module(mapexp DEPS geosem::pipeline geosem::synth geosem::eval geosem::io nlohmann_json::nlohmann_json)
