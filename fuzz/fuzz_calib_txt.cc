// Middlebury / ETH3D calib.txt.
#include "fuzz_util.h"
#include "geosem/stereo/calib.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath("_calib.txt");
  geosem::fuzz::WriteScratch(path, data, size);
  geosem::fuzz::Expect([&] { geosem::stereo::ReadTwoViewCalib(path); });
  return 0;
}
