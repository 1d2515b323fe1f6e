// geosem <command> [options]: one binary, a dispatch table of subcommands (command.h).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <memory>
#include <sstream>
#include <string>

#include "geosem/core/allocator.h"
#include "command.h"
#include "run_context.h"
#include "geosem/core/error.h"

namespace geosem::cli {
std::vector<Command>& Registry() {
  static std::vector<Command> commands;
  return commands;
}
io::RunInfo& CurrentRunInfo() {
  static io::RunInfo info;
  return info;
}
}  // namespace geosem::cli

namespace {
// A message for the terminal: control bytes and bytes that are not UTF-8 (e.g. a binary file's
// contents quoted in an error) become \xNN, so an error line never prints raw binary.
std::string TerminalSafe(const std::string& s) {
  std::string out;
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  char buf[8];
  for (size_t i = 0; i < n;) {
    const unsigned char c = p[i];
    size_t len = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) ok = (p[i + k] >> 6) == 0x2;
    if (len == 1 && (c < 0x20 || c == 0x7f)) ok = c == '\t';
    if (ok) {
      out.append(s, i, len);
      i += len;
    } else {
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
      ++i;
    }
  }
  return out;
}
}  // namespace

int main(int argc, char** argv) {
#ifdef GEOSEM_HAVE_TORCH
  // LibTorch's OpenMP threads wait between parallel regions, and how they wait is decided per
  // command from what runs beside the network (docs/pipeline.md, "Threads"; libgomp reads its
  // environment when it is loaded, before main, so geosem sets it and re-executes itself once; a
  // user's own OMP_WAIT_POLICY or GOMP_SPINCOUNT is respected):
  //  - the overlapped pipeline (geosem run's default), and every other command: passive waiting.
  //    Stereo runs on TBB beside the network there, and spinning threads steal its cores:
  //    110 ms per pair passive against 145-152 ms spinning on 2 cores. Shared cores (a robot's
  //    other processes, a build) make spinning far worse (2.75 s instead of 0.55 s per frame
  //    measured with two compilers running).
  //  - the network alone in turn (geosem infer, geosem run --no-overlap): a short bounded spin
  //    (GOMP_SPINCOUNT=20000, about 0.1 ms) between the forward pass's parallel regions, then
  //    sleep: 51-56 ms per frame against 69-74 ms passive on idle cores, +29 % with both cores
  //    taken by other work (204 against 158 ms), where unbounded spinning doubles it (327 ms).
  if (std::getenv("OMP_WAIT_POLICY") == nullptr && std::getenv("GOMP_SPINCOUNT") == nullptr) {
    bool network_alone = argc > 1 && std::string(argv[1]) == "infer";
    for (int i = 1; i < argc; ++i) network_alone |= std::string(argv[i]) == "--no-overlap";
    if (network_alone) setenv("GOMP_SPINCOUNT", "20000", 1);
    else setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    execv("/proc/self/exe", argv);  // returns only on failure: go on with libgomp's defaults
  }
#endif
  geosem::KeepFreedMemory();  // reuse freed frame buffers instead of faulting them in again (core/allocator.h)
  using namespace geosem::cli;
  CLI::App app{"geosem: online semantic 3D mapping from stereo (3DRMS)", "geosem"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("geosem ") + geosem::cli::kVersion);

  auto commands = Registry();
  std::sort(commands.begin(), commands.end(), [](const Command& a, const Command& b) { return a.path < b.path; });
  std::map<std::string, CLI::App*> nodes;  // path -> subcommand
  std::map<CLI::App*, RunFn> runs;
  std::map<CLI::App*, std::string> paths;  // subcommand -> "eval mesh"
  try {
    for (const auto& cmd : commands) {
      CLI::App* parent = &app;
      std::istringstream words(cmd.path);
      std::string word, prefix;
      std::vector<std::string> parts;
      while (words >> word) parts.push_back(word);
      for (size_t i = 0; i < parts.size(); ++i) {
        prefix += (i ? " " : "") + parts[i];
        auto it = nodes.find(prefix);
        if (it == nodes.end()) {
          CLI::App* sub = parent->add_subcommand(parts[i], i + 1 == parts.size() ? cmd.help : "");
          it = nodes.emplace(prefix, sub).first;
        }
        parent = it->second;
      }
      parent->description(cmd.help);
      paths[parent] = cmd.path;
      runs[parent] = cmd.setup(*parent);
    }
    // Groups (e.g. "eval") need one of their subcommands.
    for (auto& [path, node] : nodes)
      if (!runs.count(node)) node->require_subcommand(1);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "geosem: internal error while setting up commands: %s\n", e.what());
    return 70;
  }

  // `geosem --version` prints one line and exits 0; an unknown command names itself and lists the
  // known ones (CLI11 alone says "A subcommand is required" without naming the word).
  if (argc >= 2 && std::string(argv[1]) == "--version") {
    std::printf("geosem %s\n", kVersion);
    return 0;
  }
  {
    std::string prefix;
    for (int i = 1; i < argc; ++i) {
      const std::string word = argv[i];
      if (word.empty() || word[0] == '-') break;
      const std::string path = prefix.empty() ? word : prefix + " " + word;
      if (nodes.count(path)) {
        if (runs.count(nodes[path])) break;  // a command: CLI11 parses its options
        prefix = path;
        continue;
      }
      std::string known;
      for (const auto& [p, node] : nodes) {
        const bool child = prefix.empty() ? p.find(' ') == std::string::npos
                                          : p.rfind(prefix + " ", 0) == 0 && p.find(' ', prefix.size() + 1) == std::string::npos;
        if (child) known += (known.empty() ? "" : ", ") + (prefix.empty() ? p : p.substr(prefix.size() + 1));
      }
      std::fprintf(stderr, "geosem: unknown command '%s'%s; the commands%s are: %s (see geosem --help)\n",
                   TerminalSafe(word).c_str(), prefix.empty() ? "" : (" of '" + prefix + "'").c_str(),
                   prefix.empty() ? "" : (" of '" + prefix + "'").c_str(), known.c_str());
      return 2;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string msg = e.what();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    std::fprintf(stderr, "geosem: %s (see --help)\n", msg.c_str());
    return 2;
  }

  // The deepest selected subcommand runs.
  CLI::App* selected = &app;
  while (!selected->get_subcommands().empty()) selected = selected->get_subcommands().front();
  auto it = runs.find(selected);
  if (it == runs.end()) {
    std::fprintf(stderr, "geosem: no command given (see --help)\n");
    return 2;
  }
  const std::string name = paths[selected];
  {
    geosem::io::RunInfo& info = CurrentRunInfo();
    info.command = name;
    for (int i = 0; i < argc; ++i) info.command_line += (i ? " " : "") + std::string(argv[i]);
    info.options = selected->config_to_str(/*default_also=*/true, /*write_description=*/false);
    info.version = kVersion;
  }
  try {
    return it->second();
  } catch (const geosem::Error& e) {
    std::string msg = e.what();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    msg = TerminalSafe(msg);
    std::fprintf(stderr, "geosem %s: error: %s\n", name.c_str(), msg.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "geosem %s: internal error: %s\n", name.c_str(), TerminalSafe(e.what()).c_str());
    return 1;
  }
}
