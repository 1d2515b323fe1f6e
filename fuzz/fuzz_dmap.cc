// _dmap.bin with its image size (first two bytes, 0..255 each), both depth roles.
#include "fuzz_util.h"
#include "geosem/io/rdms.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  static const std::string path = geosem::fuzz::ScratchPath("_dmap.bin");
  geosem::fuzz::WriteScratch(path, data + 2, size - 2);
  const int w = data[0], h = data[1];
  using geosem::io::DepthRole;
  geosem::fuzz::Expect([&] { geosem::io::ReadDmap(path, w, h, DepthRole::kGroundTruth); });
  geosem::fuzz::Expect([&] { geosem::io::ReadDmap(path, w, h, DepthRole::kPrediction); });
  return 0;
}
