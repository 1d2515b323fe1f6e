// geosem manifest --dir DIR: adopts a folder of results made outside geosem (depth maps of another
// stereo tool, a hand-made mesh) by writing its geosem-manifest.json (io/run_folder.h), so that
// commands that read run folders (fuse --depth/--labels, eval depth/semantics --pred, report)
// accept it. `--verify` instead checks a folder against its manifest.
#include <cstdio>
#include <memory>
#include <string>

#include "command.h"
#include "run_context.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/io/run_folder.h"

namespace {

struct ManifestArgs {
  std::string dir;
  bool verify = false;
};

int RunManifest(const ManifestArgs& a) {
  if (a.verify) {
    geosem::io::VerifyRunFolder(a.dir, "--dir");
    const std::string outer = geosem::io::FindEnclosingRunFolder(a.dir + "/.");
    const bool own = geosem::FileExists(a.dir + "/" + geosem::io::kManifestName);
    const geosem::io::Manifest m = geosem::io::ReadManifest(own || outer.empty() ? a.dir : outer);
    std::printf("%s: a finished run of 'geosem %s' (%s), %zu files match its manifest\n", a.dir.c_str(),
                m.info.command.c_str(), m.finished.c_str(), m.files.size());
    return 0;
  }
  geosem::io::RunFolder::Adopt(a.dir, geosem::cli::CurrentRunInfo());
  std::printf("%s: wrote %s (%zu files)\n", a.dir.c_str(), geosem::io::kManifestName,
              geosem::io::ReadManifest(a.dir).files.size());
  return 0;
}

geosem::cli::Registrar reg({"manifest",
                            "Write the manifest of a folder made outside geosem (so geosem reads it), or --verify one",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<ManifestArgs>();
                              app.add_option("--dir", a->dir, "The folder")->required();
                              app.add_flag("--verify", a->verify, "Check the folder against its manifest instead");
                              return [a] { return RunManifest(*a); };
                            }});

}  // namespace
