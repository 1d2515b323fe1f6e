#include "geosem/core/output_guard.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "geosem/core/error.h"
#include "geosem/core/testing.h"

namespace geosem {
namespace {

std::string ErrorOf(const OutputGuard& g) {
  try {
    g.Check();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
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

TEST(OutputGuard, PathIsInsideComparesWholeComponents) {
  EXPECT_TRUE(PathIsInside("/a/b/c", "/a/b"));
  EXPECT_TRUE(PathIsInside("/a/b", "/a/b"));
  EXPECT_FALSE(PathIsInside("/a/bc", "/a/b"));
  EXPECT_FALSE(PathIsInside("/a", "/a/b"));
  EXPECT_TRUE(PathIsInside("/x", "/"));
}

}  // namespace
}  // namespace geosem
