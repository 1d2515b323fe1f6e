// 3DRMS _cam.txt (intrinsics + pose); the image size comes from the first two bytes.
#include "fuzz_util.h"
#include "geosem/io/rdms.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  static const std::string path = geosem::fuzz::ScratchPath("_cam.txt");
  geosem::fuzz::WriteScratch(path, data + 2, size - 2);
  const int w = data[0] * 8, h = data[1] * 8;  // 0 included: sizes are validated too
  geosem::fuzz::Expect([&] { geosem::io::ReadCamTxt(path, w, h); });
  return 0;
}
