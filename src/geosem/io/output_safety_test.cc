// Property test of the output rules as a whole (core/output_guard.h + io/run_folder.h): random
// trees of folders, files, hard links and symbolic links, random --out / --overwrite choices and
// random writes. Whatever is refused, no byte of an input and no file outside the output folder
// may ever change or disappear.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/io/run_folder.h"
#include "geosem/io/test_util.h"

namespace geosem::io {
namespace {
namespace fs = std::filesystem;
using testing::TempDir;
using testing::WriteText;

// Every entry below `dir` without following links: path -> "file:<contents>", "link:<target>", "dir".
std::map<std::string, std::string> Snapshot(const std::string& dir) {
  std::map<std::string, std::string> out;
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(dir, ec))) return out;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string rel = it->path().lexically_relative(dir).generic_string();
    if (it->is_symlink(ec)) {
      out[rel] = "link:" + fs::read_symlink(it->path(), ec).string();
    } else if (it->is_directory(ec)) {
      out[rel] = "dir";
    } else {
      std::ifstream in(it->path(), std::ios::binary);
      out[rel] = "file:" + std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
  }
  return out;
}

RunInfo Info(const std::string& command) { return RunInfo{command, "geosem " + command, "", "test"}; }

TEST(OutputSafety, RandomTreesOfLinksNeverChangeAnInputOrAFileOutsideTheOutput) {
  TempDir tmp("output_safety");
  const std::vector<std::string> names = {"vcam_0/vcam_0_f00001_dmap.bin", "vcam_0/vcam_0_f00002_dmap.bin",
                                          "vcam_2/vcam_2_f00001_dmap.bin", "mesh.ply", "run.json"};
  const std::vector<std::string> commands = {"stereo", "report", "synth"};
  int refused = 0, finished = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::mt19937 rng(1000 + trial);
    auto pick = [&](size_t n) { return static_cast<size_t>(rng() % n); };
    const std::string root = tmp.path() + "/t" + std::to_string(trial);
    const std::string seq = root + "/seq", victim = root + "/victim", out = root + "/out";
    for (const std::string& base : {seq, victim})
      for (const auto& n : names) {
        fs::create_directories(fs::path(base + "/" + n).parent_path());
        WriteText(base + "/" + n, base + " " + n);
      }
    // The output folder: absent, empty, a finished run, or an unfinished one.
    const size_t kind = pick(4);
    if (kind >= 1) fs::create_directories(out);
    if (kind == 2) {
      RunFolder rf = RunFolder::Begin(out, Info(commands[pick(commands.size())]), false);
      for (size_t i = 0; i < 1 + pick(names.size()); ++i) {
        EnsureDirectory(fs::path(out + "/" + names[i]).parent_path().string());
        WriteText(out + "/" + names[i], "old result " + names[i]);
      }
      rf.Finish();
    }
    if (kind == 3) WriteText(out + "/" + kJournalName, "{\"pid\": 999999, \"command\": \"stereo\"}");
    // Hostile extras: links (folder or file level, into the input, the victim, or dangling),
    // hard links of input files, and a user's file.
    const size_t extras = pick(4);
    for (size_t e = 0; e < extras; ++e) {
      const std::string& n = names[pick(names.size())];
      const fs::path level = pick(2) ? fs::path(n).parent_path() : fs::path(n);
      if (level.empty()) continue;
      const std::string target_base = pick(2) ? seq : victim;
      const fs::path at = fs::path(out) / level;
      std::error_code ec;
      fs::create_directories(at.parent_path(), ec);
      if (fs::exists(fs::symlink_status(at, ec))) continue;
      switch (pick(4)) {
        case 0: fs::create_symlink(fs::path(target_base) / level, at, ec); break;
        case 1: fs::create_symlink(fs::path(target_base) / "missing" / level, at, ec); break;
        case 2:
          if (level == fs::path(n)) fs::create_hard_link(fs::path(target_base) / level, at, ec);
          break;
        default: WriteText(at.string() + ".notes", "user notes"); break;
      }
    }
    // --out itself may be a link into the input or the victim, or a folder inside the input.
    std::string out_flag = out;
    const size_t how = pick(6);
    if (how == 0) {
      out_flag = root + "/outlink";
      fs::create_symlink(pick(2) ? seq : victim + "/vcam_0", out_flag);
    } else if (how == 1) {
      out_flag = seq + "/vcam_0";
    }
    const auto seq_before = Snapshot(seq), victim_before = Snapshot(victim);
    bool done = false;
    try {
      OutputGuard guard;
      guard.InputFolder(seq, "--sequence");
      guard.OutputFolder(out_flag, "--out");
      guard.Check();
      RunFolder rf = RunFolder::Begin(out_flag, Info(commands[pick(commands.size())]), pick(2) == 0);
      for (size_t w = 0; w < 1 + pick(names.size()); ++w) {
        const std::string& n = names[pick(names.size())];
        EnsureDirectory(fs::path(out_flag + "/" + n).parent_path().string());
        WriteFileAtomic(out_flag + "/" + n, "new result", 10);
      }
      rf.Finish();
      done = true;
    } catch (const Error&) {
      ++refused;
    }
    DisarmWriteGuard();
    finished += done;
    ASSERT_EQ(Snapshot(seq), seq_before) << "trial " << trial << ": an input changed";
    ASSERT_EQ(Snapshot(victim), victim_before) << "trial " << trial << ": a file outside the output changed";
  }
  // Both outcomes occur, so the property is exercised on accepted and refused runs alike.
  EXPECT_GT(refused, 50);
  EXPECT_GT(finished, 50);
}

}  // namespace
}  // namespace geosem::io
