#include "geosem/core/output_guard.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"

namespace geosem {
namespace {

std::string ErrorOf(const OutputGuard& g) {
  std::string e;
  try {
    g.Check();
  } catch (const Error& err) {
    e = err.what();
  }
  DisarmWriteGuard();  // a passing Check arms the write-time check; these tests look at Check alone
  return e;
}

TEST(OutputGuard, RefusesAnOutputThatIsAnInputThroughAnyPathSpelling) {
  testing::TempDir dir("guard_same");
  const std::string in = dir.path() + "/L.png";
  std::ofstream(in) << "x";
  std::filesystem::create_directories(dir.path() + "/sub");
  std::filesystem::create_symlink(in, dir.path() + "/link.png");
  for (const std::string& out : {in, dir.path() + "/sub/../L.png", dir.path() + "/./L.png", dir.path() + "/link.png"}) {
    OutputGuard g;
    g.InputFile(in, "--left");
    g.OutputFile(out, "--out");
    const std::string e = ErrorOf(g);
    EXPECT_NE(e.find("--out " + out + " is the input --left " + in), std::string::npos) << out << ": " << e;
  }
}

TEST(OutputGuard, RefusesOutputsInsideAnInputFolderButNotBesideIt) {
  testing::TempDir dir("guard_inside");
  const std::string seq = dir.path() + "/clear_0001";
  std::filesystem::create_directories(seq + "/vcam_0");
  OutputGuard inside;
  inside.InputFolder(seq, "--sequence");
  inside.OutputFolder(seq + "/vcam_0/out", "--out");
  EXPECT_NE(ErrorOf(inside).find("lies inside the input --sequence"), std::string::npos);
  OutputGuard same;
  same.InputFolder(seq, "--sequence");
  same.OutputFolder(seq + "/", "--out");
  EXPECT_NE(ErrorOf(same).find("is the input --sequence"), std::string::npos);
  // A sibling whose name starts like the input is not inside it.
  OutputGuard sibling;
  sibling.InputFolder(seq, "--sequence");
  sibling.OutputFolder(seq + "_out", "--out");
  EXPECT_EQ(ErrorOf(sibling), "");
  // An input inside the output folder is left to the run-folder rules.
  OutputGuard parent;
  parent.InputFolder(seq, "--sequence");
  parent.OutputFolder(dir.path(), "--out");
  EXPECT_EQ(ErrorOf(parent), "");
}

TEST(OutputGuard, RefusesTwoOutputsOnOneFile) {
  testing::TempDir dir("guard_collide");
  OutputGuard g;
  g.OutputFile(dir.path() + "/a.json", "--json");
  g.OutputFile(dir.path() + "/x/../a.json", "--report");
  EXPECT_NE(ErrorOf(g).find("are the same file"), std::string::npos);
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A checked guard arms the write-time check for the rest of the process; each test disarms it.
struct Armed {
  ~Armed() { DisarmWriteGuard(); }
};

TEST(OutputGuard, DanglingLinkIsResolvedToWhereItLeads) {
  testing::TempDir dir("guard_dangling");
  const std::string seq = dir.path() + "/seq";
  std::filesystem::create_directories(seq);
  std::filesystem::create_symlink(seq + "/new_run", dir.path() + "/out");  // points at nothing yet
  EXPECT_EQ(ResolvePath(dir.path() + "/out"), ResolvePath(seq) + "/new_run");
  OutputGuard g;
  g.InputFolder(seq, "--sequence");
  g.OutputFolder(dir.path() + "/out", "--out");
  EXPECT_NE(ErrorOf(g).find("lies inside the input --sequence"), std::string::npos);
  DisarmWriteGuard();
}

TEST(OutputGuard, WritesThroughALinkIntoAnInputAreRefusedAtTheMomentOfWriting) {
  testing::TempDir dir("guard_write");
  Armed armed;
  const std::string seq = dir.path() + "/seq", out = dir.path() + "/out", other = dir.path() + "/other";
  std::filesystem::create_directories(seq + "/vcam_0");
  std::filesystem::create_directories(out);
  std::filesystem::create_directories(other);
  std::ofstream(seq + "/vcam_0/f_dmap.bin") << "GT depth";
  OutputGuard g;
  g.InputFolder(seq, "--sequence");
  g.OutputFolder(out, "--out");
  g.Check();
  // Planted after the check (as a race would): the write itself is refused.
  std::filesystem::create_symlink(seq + "/vcam_0", out + "/vcam_0");
  const std::string e = testing::ErrorOf([&] { WriteFileAtomic(out + "/vcam_0/f_dmap.bin", "SGBM", 4); });
  EXPECT_NE(e.find("lies inside the input --sequence"), std::string::npos) << e;
  EXPECT_EQ(Slurp(seq + "/vcam_0/f_dmap.bin"), "GT depth");
  EXPECT_NE(testing::ErrorOf([&] { EnsureDirectory(out + "/vcam_0/sub"); }).find("inside the input"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(seq + "/vcam_0/sub"));
  // A link that leads out of the output folder, not into an input: refused too.
  std::filesystem::create_symlink(other, out + "/elsewhere");
  EXPECT_NE(testing::ErrorOf([&] { WriteFileAtomic(out + "/elsewhere/x.json", "{}", 2); }).find("lies outside the output folder"),
            std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(other + "/x.json"));
  // Plain files of the output folder are written as before.
  WriteFileAtomic(out + "/mesh.ply", "ply", 3);
  EXPECT_EQ(Slurp(out + "/mesh.ply"), "ply");
}

// With `input` guarded (the sequence `seq` itself or a root holding it), `seq`'s own cache is
// writable; anything else inside the input, and a cache folder that is a link into the data, is
// refused, and the data stays as it was.
void ExpectOnlyTheSequencesCacheIsWritable(const std::string& input, const std::string& seq) {
  std::filesystem::create_directories(seq + "/vcam_0");
  std::ofstream(seq + "/vcam_0/f_dmap.bin") << "GT depth";
  OutputGuard g;
  g.InputFolder(input, "--data");
  g.Check();
  EnsureDirectory(seq + "/.geosem-cache/raw-sgbm-1");
  WriteFileAtomic(seq + "/.geosem-cache/raw-sgbm-1/f_dmap.bin", "raw", 3);
  EXPECT_EQ(Slurp(seq + "/.geosem-cache/raw-sgbm-1/f_dmap.bin"), "raw");
  EXPECT_NE(testing::ErrorOf([&] { WriteFileAtomic(seq + "/vcam_0/f_dmap.bin", "x", 1); }).find("inside the input --data"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { WriteFileAtomic(input + "/.geosem-cachex", "x", 1); }).find("inside the input --data"),
            std::string::npos);
  std::filesystem::create_symlink(seq + "/vcam_0", seq + "/.geosem-cache/raw-sgbm-2");
  EXPECT_NE(testing::ErrorOf([&] { WriteFileAtomic(seq + "/.geosem-cache/raw-sgbm-2/f_dmap.bin", "x", 1); })
                .find("inside the input --data"),
            std::string::npos);
  EXPECT_EQ(Slurp(seq + "/vcam_0/f_dmap.bin"), "GT depth");
}

TEST(OutputGuard, AnInputsOwnCacheIsWritableButNotThroughALink) {
  testing::TempDir dir("guard_cache");
  Armed armed;
  ExpectOnlyTheSequencesCacheIsWritable(dir.path() + "/seq", dir.path() + "/seq");
}

// `geosem train --data ROOT` (a root of sequences, as scripts/train_shipped_model.sh gives it):
// each sequence's own cache is writable, nothing else in the root is, and a cache that is a link
// still is refused.
TEST(OutputGuard, TheCachesOfTheSequencesOfAnInputRootAreWritable) {
  testing::TempDir dir("guard_root_cache");
  Armed armed;
  ExpectOnlyTheSequencesCacheIsWritable(dir.path() + "/train", dir.path() + "/train/clear_0003");
}

TEST(OutputGuard, NothingIsCheckedBeforeAGuardIsArmed) {
  testing::TempDir dir("guard_unarmed");
  DisarmWriteGuard();
  std::filesystem::create_directories(dir.path() + "/a");
  std::filesystem::create_symlink(dir.path() + "/a", dir.path() + "/b");
  WriteFileAtomic(dir.path() + "/b/x", "1", 1);  // library users without a guard: writes as asked
  EXPECT_EQ(Slurp(dir.path() + "/a/x"), "1");
}

TEST(OutputGuard, PathIsInsideComparesWholeComponents) {
  EXPECT_TRUE(PathIsInside("/a/b/c", "/a/b"));
  EXPECT_TRUE(PathIsInside("/a/b", "/a/b"));
  EXPECT_FALSE(PathIsInside("/a/bc", "/a/b"));
  EXPECT_FALSE(PathIsInside("/a", "/a/b"));
  EXPECT_TRUE(PathIsInside("/x", "/"));
}

}  // namespace
}  // namespace geosem
