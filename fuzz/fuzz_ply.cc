// PLY: ASCII and both binary byte orders, meshes and point clouds.
#include "fuzz_util.h"
#include "geosem/io/ply.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath(".ply");
  geosem::fuzz::WriteScratch(path, data, size);
  geosem::fuzz::Expect([&] { geosem::io::ReadPlyMesh(path); });
  geosem::fuzz::Expect([&] { geosem::io::ReadPlyPointCloud(path); });
  return 0;
}
