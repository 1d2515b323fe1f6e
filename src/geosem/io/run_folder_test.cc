#include "geosem/io/run_folder.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/io/rdms.h"
#include "geosem/io/test_util.h"

namespace geosem::io {
namespace {
namespace fs = std::filesystem;
using testing::TempDir;
using testing::WriteText;

RunInfo Info(const std::string& command) { return RunInfo{command, "geosem " + command + " --out X", "a = 1", "0.1.0"}; }

using ::geosem::testing::ErrorOf;

void MakeRun(const std::string& dir, const std::string& command, const std::vector<std::string>& files) {
  RunFolder rf = RunFolder::Begin(dir, Info(command), /*overwrite=*/true);
  for (const auto& f : files) {
    EnsureDirectory(fs::path(dir + "/" + f).parent_path().string());
    WriteText(dir + "/" + f, "contents of " + f);
  }
  rf.Finish();
}

TEST(RunFolder, ManifestListsEveryFileWithSizeAndCrcAndVerifies) {
  TempDir t("rf_manifest");
  const std::string dir = t.path() + "/run";
  MakeRun(dir, "stereo", {"a.json", "vcam_0/x_dmap.bin", "vcam_2/y_dmap.bin"});
  EXPECT_FALSE(FileExists(dir + "/" + kJournalName));
  const Manifest m = ReadManifest(dir);
  ASSERT_EQ(m.files.size(), 3u);
  EXPECT_EQ(m.files[0].path, "a.json");
  EXPECT_EQ(m.files[1].path, "vcam_0/x_dmap.bin");
  EXPECT_EQ(m.files[0].size, std::string("contents of a.json").size());
  EXPECT_EQ(m.files[0].crc32, FileCrc32(dir + "/a.json"));
  EXPECT_EQ(m.info.command, "stereo");
  EXPECT_EQ(m.info.options, "a = 1");
  EXPECT_EQ(ErrorOf([&] { VerifyRunFolder(dir, "--depth"); }), "");
}

TEST(RunFolder, VerifyRefusesChangedMissingExtraAndUnfinished) {
  TempDir t("rf_verify");
  const std::string dir = t.path() + "/run";
  MakeRun(dir, "stereo", {"a.bin", "b.bin"});
  WriteText(dir + "/a.bin", "contents of a.biN");  // same size, other bytes
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(dir, "--depth"); }).find("a.bin differs"), std::string::npos);
  EXPECT_EQ(ErrorOf([&] { VerifyRunFolder(dir, "--depth", /*checksums=*/false); }), "");
  WriteText(dir + "/a.bin", "short");
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(dir, "--depth"); }).find("has 5 bytes"), std::string::npos);
  MakeRun(dir, "stereo", {"a.bin", "b.bin"});
  WriteText(dir + "/stale.bin", "old");
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(dir, "--depth"); }).find("stale.bin is not in its run's manifest"),
            std::string::npos);
  fs::remove(dir + "/stale.bin");
  fs::remove(dir + "/b.bin");
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(dir, "--depth"); }).find("b.bin is listed in its manifest but missing"),
            std::string::npos);
  fs::rename(dir + "/" + std::string(kManifestName), dir + "/" + std::string(kJournalName));
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(dir, "--depth"); }).find("unfinished geosem run"), std::string::npos);
  const std::string plain = t.path() + "/plain";
  EnsureDirectory(plain);
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(plain, "--pred"); }).find("no geosem-manifest.json"), std::string::npos);
  EXPECT_FALSE(VerifyIfGeosemFolder(plain, "--sequence"));
}

TEST(RunFolder, BeginRefusesFinishedAndForeignFoldersAndOverwriteRemovesOnlyListedFiles) {
  TempDir t("rf_begin");
  const std::string dir = t.path() + "/run";
  MakeRun(dir, "stereo", {"a.bin", "sub/b.bin"});
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(dir, Info("stereo"), false); }).find("already holds a finished run"),
            std::string::npos);
  // --overwrite: the old files go, the new run's manifest lists only its own.
  {
    RunFolder rf = RunFolder::Begin(dir, Info("stereo"), true);
    EXPECT_FALSE(FileExists(dir + "/a.bin"));
    EXPECT_FALSE(FileExists(dir + "/sub"));
    WriteText(dir + "/c.bin", "c");
    rf.Finish();
  }
  ASSERT_EQ(ReadManifest(dir).files.size(), 1u);
  // A user's file in a finished run: refused even with --overwrite, nothing removed.
  WriteText(dir + "/notes.txt", "mine");
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(dir, Info("stereo"), true); }).find("notes.txt, which its manifest"),
            std::string::npos);
  EXPECT_TRUE(FileExists(dir + "/c.bin"));
  EXPECT_TRUE(FileExists(dir + "/notes.txt"));
  // A folder geosem never wrote: refused.
  const std::string foreign = t.path() + "/foreign";
  EnsureDirectory(foreign);
  WriteText(foreign + "/x.txt", "x");
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(foreign, Info("run"), true); }).find("holds no geosem run"),
            std::string::npos);
  EXPECT_TRUE(FileExists(foreign + "/x.txt"));
}

TEST(RunFolder, UnfinishedRunIsReplacedAndDeadTemporariesRemoved) {
  TempDir t("rf_unfinished");
  const std::string dir = t.path() + "/run";
  EnsureDirectory(dir + "/vcam_0");
  // A journal of a process that is gone (pid 1 is alive, so use an unlikely one).
  WriteText(dir + "/" + std::string(kJournalName), "{\"command\": \"stereo\", \"pid\": 999999}");
  WriteText(dir + "/vcam_0/a_dmap.bin", "partial");
  WriteText(dir + "/vcam_0/b_dmap.bin.tmp-999999-3", "half");
  WriteText(dir + "/vcam_0/c_dmap.bin.tmp-" + std::to_string(getpid()) + "-1", "ours: alive");
  RunFolder rf = RunFolder::Begin(dir, Info("stereo"), false);
  EXPECT_FALSE(FileExists(dir + "/vcam_0/a_dmap.bin"));
  EXPECT_FALSE(FileExists(dir + "/vcam_0/b_dmap.bin.tmp-999999-3"));
  EXPECT_TRUE(FileExists(dir + "/vcam_0/c_dmap.bin.tmp-" + std::to_string(getpid()) + "-1"));
  rf.Finish();
  EXPECT_TRUE(ReadManifest(dir).files.empty());  // living temporaries are not results
  // A journal of a living process (this one, seen from another run): refused.
  TempDir t2("rf_alive");
  const std::string busy = t2.path() + "/run";
  EnsureDirectory(busy);
  WriteText(busy + "/" + std::string(kJournalName), "{\"command\": \"run\", \"pid\": 1}");
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(busy, Info("run"), true); }).find("another geosem process (pid 1"),
            std::string::npos);
}

TEST(RunFolder, SubfolderVerifiesAgainstTheEnclosingManifestAndAnnexKeepsItValid) {
  TempDir t("rf_sub");
  const std::string dir = t.path() + "/infer";
  MakeRun(dir, "infer", {"clear_0001/vcam_0/x_sem.png", "cloudy_0001/vcam_0/y_sem.png", "timings.json"});
  EXPECT_EQ(ErrorOf([&] { VerifyRunFolder(dir + "/clear_0001", "--labels"); }), "");
  WriteText(dir + "/clear_0001/vcam_0/z_sem.png", "stale");
  EXPECT_NE(ErrorOf([&] { VerifyRunFolder(dir + "/clear_0001", "--labels"); }).find("z_sem.png is not in"),
            std::string::npos);
  fs::remove(dir + "/clear_0001/vcam_0/z_sem.png");
  WriteRunFolderAnnex(dir, "eval_depth.json", "{\"abs_rel\": 0.1}\n");
  WriteRunFolderAnnex(dir, "eval_depth.json", "{\"abs_rel\": 0.2}\n");  // replaced, listed once
  EXPECT_EQ(ErrorOf([&] { VerifyRunFolder(dir, "--pred"); }), "");
  EXPECT_EQ(ReadManifest(dir).files.size(), 4u);
  EXPECT_NE(ErrorOf([&] { WriteRunFolderAnnex(dir, "timings.json", "{}"); }).find("one of the run's own results"),
            std::string::npos);
}

TEST(DepthPolicy, GroundTruthAndPredictionRules) {
  DepthImage d(4, 2, 2.0f);
  EXPECT_EQ(ErrorOf([&] { ValidateDepth(d, "gt.bin", DepthRole::kGroundTruth); }), "");
  d(1, 0) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(ErrorOf([&] { ValidateDepth(d, "gt.bin", DepthRole::kGroundTruth); }).find("1 depth values are not finite"),
            std::string::npos);
  EXPECT_EQ(ErrorOf([&] { ValidateDepth(d, "p.bin", DepthRole::kPrediction); }), "");  // a hole in a prediction
  d(2, 1) = -1.0f;
  EXPECT_NE(ErrorOf([&] { ValidateDepth(d, "p.bin", DepthRole::kPrediction); }).find("1 depth values are negative"),
            std::string::npos);
  DepthImage nan(3, 3, std::numeric_limits<float>::quiet_NaN());
  EXPECT_NE(ErrorOf([&] { ValidateDepth(nan, "p.bin", DepthRole::kPrediction); }).find("every depth value is NaN"),
            std::string::npos);
  DepthImage zero(3, 3, 0.0f);  // stereo found nothing: allowed
  EXPECT_EQ(ErrorOf([&] { ValidateDepth(zero, "p.bin", DepthRole::kPrediction); }), "");
}

TEST(DepthPolicy, ByteSwappedFileIsNamedAsSuch) {
  TempDir t("rf_swap");
  DepthImage d(16, 8);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 16; ++x) d(x, y) = 1.0f + 0.37f * x + 0.11f * y;
  const std::string p = t.path() + "/d_dmap.bin";
  WriteDmap(p, d);
  EXPECT_EQ(ReadDmap(p, 16, 8)(3, 2), d(3, 2));
  auto bytes = testing::Bytes(p);
  for (size_t i = 0; i + 3 < bytes.size(); i += 4) {
    std::swap(bytes[i], bytes[i + 3]);
    std::swap(bytes[i + 1], bytes[i + 2]);
  }
  testing::WriteBytes(p, bytes);
  for (DepthRole role : {DepthRole::kGroundTruth, DepthRole::kPrediction})
    EXPECT_NE(ErrorOf([&] { ReadDmap(p, 16, 8, role); }).find("looks byte-swapped"), std::string::npos);
}

TEST(LabelPolicy, IdsAboveElevenAreRefusedEverywhere) {
  LabelImage l(3, 2, 4);
  EXPECT_EQ(ErrorOf([&] { ValidateLabels(l, "x.png"); }), "");
  l(0, 0) = 11;  // raw Background of the real 2017 data
  EXPECT_EQ(ErrorOf([&] { ValidateLabels(l, "x.png"); }), "");
  l(1, 1) = 200;
  l(2, 1) = 12;
  EXPECT_NE(ErrorOf([&] { ValidateLabels(l, "x.png"); }).find("x.png: class ids 12, 200 outside 0..11"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ValidateClassIds({1, 2, 255}, "m.ply", "vertex labels"); }).find("vertex labels 255"),
            std::string::npos);
}

TEST(RunFolder, ManifestNamingFilesOutsideTheFolderIsRefusedAndNothingIsRemoved) {
  TempDir t("rf_escape");
  const std::string dir = t.path() + "/run";
  MakeRun(dir, "stereo", {"a.bin"});
  WriteText(t.path() + "/precious.txt", "keep me");
  std::string m = ReadFileText(dir + "/" + std::string(kManifestName));
  const size_t at = m.find("\"a.bin\"");
  ASSERT_NE(at, std::string::npos);
  m.replace(at, 7, "\"../precious.txt\"");
  WriteText(dir + "/" + std::string(kManifestName), m);
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(dir, Info("stereo"), true); }).find("not a plain relative path"),
            std::string::npos);
  EXPECT_TRUE(FileExists(t.path() + "/precious.txt"));
}

TEST(RunFolder, ManifestNumbersOutOfRangeAreRefusedWithTheirName) {
  // Found by fuzz_manifest: a size of 1.5e89 was cast to uint64 (undefined behaviour).
  TempDir t("rf_numbers");
  const std::string dir = t.path() + "/run";
  MakeRun(dir, "stereo", {"a.bin"});
  const std::string path = dir + "/" + std::string(kManifestName);
  const std::string good = ReadFileText(path);
  const size_t at = good.find("\"size\": ");
  ASSERT_NE(at, std::string::npos);
  const size_t end = good.find_first_of(",\n}", at + 8);
  for (const std::string bad : {"1.54478e+89", "-3", "2.5", "\"12\"", "18446744073709551616"}) {
    std::string m = good;
    m.replace(at + 8, end - at - 8, bad);
    WriteText(path, m);
    const std::string e = ErrorOf([&] { ReadManifest(dir); });
    EXPECT_NE(e.find("malformed manifest"), std::string::npos) << bad << ": " << e;
  }
  for (const std::string bad : {"1e30", "-2147483649", "1.5"}) {
    std::string m = good;
    const size_t f = m.find("\"format\": ");
    ASSERT_NE(f, std::string::npos);
    m.replace(f + 10, 1, bad);
    WriteText(path, m);
    const std::string e = ErrorOf([&] { ReadManifest(dir); });
    EXPECT_NE(e.find("malformed manifest"), std::string::npos) << bad << ": " << e;
  }
  WriteText(path, good);
  EXPECT_NO_THROW(ReadManifest(dir));
}

TEST(RunFolder, LinksInsideAnOutputFolderAreRefusedAndNothingIsRemoved) {
  TempDir tmp("rf_links");
  const std::string seq = tmp.path() + "/seq", other = tmp.path() + "/other";
  fs::create_directories(seq + "/vcam_0");
  fs::create_directories(other + "/vcam_0");
  WriteText(seq + "/vcam_0/vcam_0_f00001_dmap.bin", "GT");
  WriteText(other + "/vcam_0/vcam_0_f00001_dmap.bin", "user's");
  // A folder holding only a link is not "nothing here".
  const std::string only_link = tmp.path() + "/only_link";
  fs::create_directories(only_link);
  fs::create_symlink(seq + "/vcam_0", only_link + "/vcam_0");
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(only_link, Info("stereo"), true); }).find("holds the symbolic link vcam_0"),
            std::string::npos);
  // A finished run whose vcam_0 was replaced by a link to a folder with files of the same names:
  // --overwrite refuses and removes nothing on either side of the link.
  const std::string run = tmp.path() + "/run";
  MakeRun(run, "stereo", {"vcam_0/vcam_0_f00001_dmap.bin", "stereo_run.json"});
  fs::remove_all(run + "/vcam_0");
  fs::create_symlink(other + "/vcam_0", run + "/vcam_0");
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(run, Info("stereo"), true); }).find("symbolic link"), std::string::npos);
  EXPECT_EQ(testing::Bytes(other + "/vcam_0/vcam_0_f00001_dmap.bin").size(), 6u);
  EXPECT_TRUE(fs::exists(run + "/stereo_run.json"));
  EXPECT_TRUE(fs::exists(run + "/" + kManifestName));
  // A link that appears while the run works is not listed as a result: Finish refuses.
  const std::string live = tmp.path() + "/live";
  RunFolder rf = RunFolder::Begin(live, Info("stereo"), false);
  fs::create_symlink(seq + "/vcam_0/vcam_0_f00001_dmap.bin", live + "/planted.bin");
  EXPECT_NE(ErrorOf([&] { rf.Finish(); }).find("symbolic link appeared"), std::string::npos);
  EXPECT_FALSE(fs::exists(live + "/" + kManifestName));
}

TEST(RunFolder, OverwriteReplacesOnlyARunOfTheSameCommand) {
  TempDir tmp("rf_kind");
  const std::string seq = tmp.path() + "/seq";
  MakeRun(seq, "synth", {"vcam_0/vcam_0_f00001_undist.png", "vcam_0/vcam_0_f00001_dmap.bin"});
  const std::string e = ErrorOf([&] { RunFolder::Begin(seq, Info("report"), true); });
  EXPECT_NE(e.find("holds a finished run of 'geosem synth', not of 'geosem report'"), std::string::npos) << e;
  EXPECT_TRUE(fs::exists(seq + "/vcam_0/vcam_0_f00001_undist.png"));
  EXPECT_TRUE(fs::exists(seq + "/vcam_0/vcam_0_f00001_dmap.bin"));
  // An adopted folder (geosem manifest --dir) belongs to no command that could replace it.
  const std::string adopted = tmp.path() + "/adopted";
  fs::create_directories(adopted);
  WriteText(adopted + "/depth.bin", "mine");
  RunFolder::Adopt(adopted, Info("manifest"));
  EXPECT_NE(ErrorOf([&] { RunFolder::Begin(adopted, Info("stereo"), true); }).find("not of 'geosem stereo'"),
            std::string::npos);
  EXPECT_TRUE(fs::exists(adopted + "/depth.bin"));
  // The same command (and demo for synth's sequences) replaces it as before.
  RunFolder rf = RunFolder::Begin(seq, Info("demo"), true);
  EXPECT_FALSE(fs::exists(seq + "/vcam_0/vcam_0_f00001_dmap.bin"));
  rf.Finish();
}

}  // namespace
}  // namespace geosem::io
