// What a command knows about its own invocation (set by main.cc before the command runs), and the
// run-folder helpers every command that writes a folder uses (io/run_folder.h).
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "geosem/io/run_folder.h"

namespace geosem::cli {

inline constexpr const char* kVersion = "0.1.0";

// The running command: name, command line, every option's value, version.
io::RunInfo& CurrentRunInfo();

// Starts writing run folder `dir` (refusals and --overwrite: io::RunFolder::Begin).
inline io::RunFolder BeginRunFolder(const std::string& dir, bool overwrite, const std::string& flag = "--out") {
  return io::RunFolder::Begin(dir, CurrentRunInfo(), overwrite, flag);
}

inline void AddOverwriteFlag(CLI::App& app, bool* overwrite) {
  app.add_flag("--overwrite", *overwrite,
               "Replace the finished geosem run already in the output folder (only the files its manifest lists)");
}

}  // namespace geosem::cli
