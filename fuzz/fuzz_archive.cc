// The structural check of a LibTorch archive (net/archive_check.h) that every model-file load runs
// before LibTorch: zip directory and pickles. LibTorch-free, so it runs in CI; seeds are
// fuzz_model's (real geosem model files).
#include "fuzz_util.h"
#include "geosem/net/archive_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  // Half the inputs get matching checksums, so that the pickle walk behind the CRC check is
  // fuzzed too (a mutation almost never keeps a CRC right).
  if (size & 1) geosem::net::RecomputeTorchArchiveCrcs(&bytes);
  geosem::fuzz::Expect([&] { geosem::net::CheckTorchArchiveBytes(bytes, "model.pt"); });
  return 0;
}
