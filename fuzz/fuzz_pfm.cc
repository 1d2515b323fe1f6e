// PFM (Middlebury / ETH3D disparities).
#include "fuzz_util.h"
#include "geosem/io/pfm.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath(".pfm");
  geosem::fuzz::WriteScratch(path, data, size);
  geosem::fuzz::Expect([&] { geosem::io::ReadPfm(path); });
  return 0;
}
