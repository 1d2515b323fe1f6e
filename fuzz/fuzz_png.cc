// PNG through geosem's libpng wrapper: every reader (RGB, gray 8/16, palette indices, info, label policy).
#include "fuzz_util.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath(".png");
  geosem::fuzz::WriteScratch(path, data, size);
  using namespace geosem;
  fuzz::Expect([&] { io::ReadPngInfo(path); });
  fuzz::Expect([&] { io::ReadPngRgb(path); });
  fuzz::Expect([&] { io::ReadPngGray8(path); });
  fuzz::Expect([&] { io::ReadPngGray16(path); });
  fuzz::Expect([&] { io::ReadLabelPng(path); });
  return 0;
}
