// The .gstsdf semantic TSDF map (versioned, CRC-32).
#include "fuzz_util.h"
#include "geosem/map/map_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath(".gstsdf");
  geosem::fuzz::WriteScratch(path, data, size);
  geosem::fuzz::Expect([&] { geosem::LoadMap(path); });
  return 0;
}
