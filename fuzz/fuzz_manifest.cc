// geosem-manifest.json of a run folder.
#include <filesystem>

#include "fuzz_util.h"
#include "geosem/io/run_folder.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    const std::string d = geosem::fuzz::ScratchPath("-manifest");
    std::filesystem::create_directories(d);
    return d;
  }();
  geosem::fuzz::WriteScratch(dir + "/" + geosem::io::kManifestName, data, size);
  geosem::fuzz::Expect([&] { geosem::io::ReadManifest(dir); });
  geosem::fuzz::Expect([&] { geosem::io::VerifyRunFolder(dir, "--fuzz", true); });
  return 0;
}
