// _scores.bin (quantised class probabilities).
#include "fuzz_util.h"
#include "geosem/io/class_scores.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath("_scores.bin");
  geosem::fuzz::WriteScratch(path, data, size);
  geosem::fuzz::Expect([&] { geosem::io::ReadClassScores(path); });
  return 0;
}
