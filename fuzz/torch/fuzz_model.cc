// The model file (.pt / .ckpt): a LibTorch archive with geosem's JSON meta and weights. Loads it
// the way every command does (meta first, then the network of that architecture and its weights).
// LibTorch itself is not instrumented (Debian's build); geosem's meta, config and weight checks are.
#include "../fuzz_util.h"
#include "geosem/net/model_file.h"
#include "geosem/net/model_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = geosem::fuzz::ScratchPath(".pt");
  static const bool once = [] {
    torch::set_num_threads(1);
    return true;
  }();
  (void)once;
  geosem::fuzz::WriteScratch(path, data, size);
  geosem::fuzz::Expect([&] { geosem::net::ReadModelFileInfo(path); });
  geosem::fuzz::Expect([&] {
    geosem::net::ModelFileInfo info;
    geosem::net::LoadModelFile(path, &info);
  });
  return 0;
}
