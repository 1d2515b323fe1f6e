#include "geosem/io/rdms.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/parallel.h"
#include "geosem/core/progress.h"
#include "geosem/io/ply.h"
#include "geosem/io/png.h"
#include "geosem/io/run_folder.h"

namespace geosem::io {
namespace fs = std::filesystem;

namespace {

// Highest raw id a label PNG may hold (real 2017 data has 11; ids above 9 mean Background).
constexpr int kMaxRawLabelId = 11;

bool ParseUInt(const std::string& s, int* v) {
  if (s.empty() || s.size() > 9) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  *v = std::stoi(s);
  return true;
}

// "vcam_<k>" -> k
bool ParseCamDir(const std::string& name, int* cam) {
  return name.rfind("vcam_", 0) == 0 && ParseUInt(name.substr(5), cam);
}

// "vcam_<k>_f<NNNNN><suffix>" with the folder's k -> frame
bool ParseFrameFile(const std::string& name, int cam, int* frame) {
  const std::string prefix = "vcam_" + std::to_string(cam) + "_f";
  if (name.rfind(prefix, 0) != 0) return false;
  size_t e = prefix.size();
  while (e < name.size() && name[e] >= '0' && name[e] <= '9') ++e;
  if (e == prefix.size() || e >= name.size() || name[e] != '_') return false;
  return ParseUInt(name.substr(prefix.size(), e - prefix.size()), frame);
}

bool HasCamDirs(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return false;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    int k;
    if (e.is_directory(ec) && ParseCamDir(e.path().filename().string(), &k)) return true;
  }
  return false;
}

std::string Join(const std::vector<std::string>& v, const char* sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

}  // namespace

const std::vector<std::string>& Environments() {
  static const std::vector<std::string> envs = {"clear", "cloudy", "overcast", "sunset", "twilight"};
  return envs;
}

void CheckEnvironment(const std::string& env) {
  const auto& envs = Environments();
  if (std::find(envs.begin(), envs.end(), env) == envs.end())
    Fail("unknown environment '", env, "' (expected one of ", Join(envs, ", "), ")");
}

std::string FrameStem(int cam, int frame) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "vcam_%d_f%05d", cam, frame);
  return buf;
}

std::string FramePath(const std::string& seq_dir, int cam, int frame, const char* suffix) {
  return seq_dir + "/vcam_" + std::to_string(cam) + "/" + FrameStem(cam, frame) + suffix;
}

std::string GtModelPath(const std::string& root, const std::string& scene) {
  return root + "/model_10mm_" + scene + ".ply";
}

// ---------------------------------------------------------------- _cam.txt

CamFile ReadCamTxt(const std::string& path, int width, int height) {
  const std::string text = ReadFileText(path);
  std::vector<double> v;
  std::istringstream ss(text);
  std::string tok;
  while (ss >> tok) {
    double x = 0;
    const char* first = tok.c_str();
    const char* last = first + tok.size();
    if (*first == '+') ++first;
    const auto [ptr, ec] = std::from_chars(first, last, x);
    if (ec != std::errc() || ptr != last) {
      if (ec == std::errc::result_out_of_range) Fail(path, ": number '", tok, "' is out of range");
      Fail(path, ": '", tok, "' is not a number (expected 11 numbers: fx fy cx cy qw qx qy qz tx ty tz)");
    }
    v.push_back(x);
  }
  GEOSEM_CHECK(v.size() == 11, path, ": expected 11 numbers (fx fy cx cy qw qx qy qz tx ty tz), found ", v.size());
  static const char* kNames[11] = {"fx", "fy", "cx", "cy", "qw", "qx", "qy", "qz", "tx", "ty", "tz"};
  for (int i = 0; i < 11; ++i) GEOSEM_CHECK(std::isfinite(v[i]), path, ": ", kNames[i], " is not finite (", v[i], ")");
  CamFile out;
  out.camera = PinholeCamera(v[0], v[1], v[2], v[3], width, height);
  out.camera.Check(path);
  out.cam_from_world = Rigid3d::FromWxyz(v[4], v[5], v[6], v[7], Eigen::Vector3d(v[8], v[9], v[10]), path);
  // A quaternion that is already unit to double precision is kept bit for bit, so that files
  // round-trip exactly.
  const double n2 = v[4] * v[4] + v[5] * v[5] + v[6] * v[6] + v[7] * v[7];
  if (std::abs(n2 - 1.0) <= 8 * std::numeric_limits<double>::epsilon())
    out.cam_from_world.rotation = Eigen::Quaterniond(v[4], v[5], v[6], v[7]);
  return out;
}

void WriteCamTxt(const std::string& path, const PinholeCamera& camera, const Rigid3d& cam_from_world) {
  const Eigen::Quaterniond& q = cam_from_world.rotation;
  const Eigen::Vector3d& t = cam_from_world.translation;
  const double v[11] = {camera.fx, camera.fy, camera.cx, camera.cy, q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()};
  for (double x : v) GEOSEM_CHECK(std::isfinite(x), path, ": cannot write a camera with non-finite values");
  GEOSEM_CHECK(camera.fx > 0 && camera.fy > 0, path, ": cannot write a camera with non-positive focal lengths");
  GEOSEM_CHECK(std::abs(q.norm() - 1.0) <= 1e-3, path, ": cannot write a non-unit quaternion (norm ", q.norm(), ")");
  std::string s;
  for (int i = 0; i < 11; ++i) {
    char buf[40];
    const auto r = std::to_chars(buf, buf + sizeof(buf), v[i]);  // shortest exact representation
    s.append(buf, r.ptr);
    s.push_back(i < 10 ? ' ' : '\n');
  }
  WriteFileAtomic(path, s.data(), s.size());
}

// ---------------------------------------------------------------- _dmap.bin

void ValidateDepth(const DepthImage& depth, const std::string& path, DepthRole role) {
  size_t nonzero = 0, nonfinite = 0, implausible = 0, negative = 0;
  float first_negative = 0;
  for (float z : depth.vec()) {
    if (z == 0) continue;
    ++nonzero;
    const float a = std::abs(z);
    if (!std::isfinite(z)) {
      ++nonfinite;
      ++implausible;
    } else if (a > 1e4f || a < 1e-6f) {
      ++implausible;
    }
    if (z < 0 && std::isfinite(z) && negative++ == 0) first_negative = z;
  }
  const size_t n = depth.size();
  GEOSEM_CHECK(!(n > 0 && nonfinite == n), path, ": every depth value is NaN or infinite: not a depth map");
  GEOSEM_CHECK(!(nonzero > 0 && implausible * 2 > nonzero), path, ": ", implausible, " of ", nonzero,
               " non-zero depth values are not plausible metres (non-finite, above 1e4 or below 1e-6): the file "
               "looks byte-swapped (little-endian) or of another layout; _dmap.bin is big-endian column-major float32");
  GEOSEM_CHECK(negative == 0, path, ": ", negative, " depth values are negative (e.g. ", first_negative,
               "); depth is metres along the optical axis, 0 = none");
  if (role == DepthRole::kGroundTruth)
    GEOSEM_CHECK(nonfinite == 0, path, ": ", nonfinite,
                 " depth values are not finite; ground-truth depth uses 0 for \"no depth\"");
}

namespace {
// width * height big-endian float32 in column-major order (the _dmap.bin layout); the size is checked.
ImageF DecodeDmapFloats(const std::vector<uint8_t>& bytes, int width, int height) {
  ImageF out(width, height);
  size_t i = 0;
  for (int x = 0; x < width; ++x) {
    for (int y = 0; y < height; ++y, i += 4) {  // column-major: (x, y) at x * height + y
      const uint32_t u = (uint32_t(bytes[i]) << 24) | (uint32_t(bytes[i + 1]) << 16) | (uint32_t(bytes[i + 2]) << 8) |
                         uint32_t(bytes[i + 3]);
      float f;
      std::memcpy(&f, &u, 4);
      out(x, y) = f;
    }
  }
  return out;
}
}  // namespace

DepthImage ReadDmap(const std::string& path, int width, int height, DepthRole role) {
  GEOSEM_CHECK(width > 0 && height > 0, path, ": dmap needs a positive image size, got ", width, "x", height);
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  const size_t expect = static_cast<size_t>(width) * height * 4;
  GEOSEM_CHECK(bytes.size() == expect, path, ": dmap has ", bytes.size(), " bytes, expected ", expect, " (", width,
               "x", height, " float32 of the matching image)");
  DepthImage depth = DecodeDmapFloats(bytes, width, height);
  ValidateDepth(depth, path, role);
  return depth;
}

void ValidateUncertaintyMap(const ImageF& map, const std::string& where, UncertaintyKind kind) {
  const bool conf = kind == UncertaintyKind::kConfidence;
  for (size_t i = 0; i < map.size(); ++i) {
    const float v = map.data()[i];
    if (std::isfinite(v) && v >= 0 && (!conf || v <= 1)) continue;
    Fail(where, ": ", conf ? "class confidence" : "depth uncertainty", " at pixel (", i % map.width(), ", ",
         i / map.width(), ") is ", v, conf ? " (must be a probability in [0, 1])" : " (must be finite and >= 0 m)");
  }
}

ImageF ReadUncertaintyMap(const std::string& path, int width, int height, UncertaintyKind kind) {
  GEOSEM_CHECK(width > 0 && height > 0, path, ": needs a positive image size, got ", width, "x", height);
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  const size_t expect = static_cast<size_t>(width) * height * 4;
  GEOSEM_CHECK(bytes.size() == expect, path, ": has ", bytes.size(), " bytes, expected ", expect, " (", width, "x",
               height, " float32 of the matching image, the _dmap.bin format)");
  ImageF map = DecodeDmapFloats(bytes, width, height);
  ValidateUncertaintyMap(map, path, kind);
  return map;
}

void WriteDmap(const std::string& path, const DepthImage& depth) {
  GEOSEM_CHECK(depth.width() > 0 && depth.height() > 0, path, ": cannot write an empty dmap");
  std::vector<uint8_t> out(depth.size() * 4);
  size_t i = 0;
  for (int x = 0; x < depth.width(); ++x) {
    for (int y = 0; y < depth.height(); ++y, i += 4) {
      uint32_t u;
      const float f = depth(x, y);
      std::memcpy(&u, &f, 4);
      out[i] = uint8_t(u >> 24), out[i + 1] = uint8_t(u >> 16), out[i + 2] = uint8_t(u >> 8), out[i + 3] = uint8_t(u);
    }
  }
  WriteFileAtomic(path, out.data(), out.size());
}

// ---------------------------------------------------------------- label PNGs

void ValidateLabels(const LabelImage& labels, const std::string& path) {
  ValidateClassIds(labels.vec(), path, "class ids");
}

void ValidateClassIds(const std::vector<uint8_t>& values, const std::string& path, const std::string& what) {
  std::set<int> bad;
  for (uint8_t id : values)
    if (id > kMaxRawLabelId) bad.insert(id);
  if (bad.empty()) return;
  std::string ids;
  int shown = 0;
  for (int id : bad) {
    if (shown++ == 8) {
      ids += ", ...";
      break;
    }
    ids += (ids.empty() ? "" : ", ") + std::to_string(id);
  }
  Fail(path, ": ", what, " ", ids, " outside 0..", kMaxRawLabelId, " (the class table: 0 Unknown .. 9 Background)");
}

LabelImage ReadLabelPng(const std::string& path) {
  LabelImage labels = ReadPngIndices(path);
  ValidateLabels(labels, path);
  return labels;
}

std::vector<Rgb8> LabelPalette() {
  std::vector<Rgb8> pal(kMaxRawLabelId + 1);
  for (int id = 0; id <= kMaxRawLabelId; ++id) pal[id] = ClassTable::Color(ClassTable::ToChallengeId(id));
  return pal;
}

void WriteLabelPng(const std::string& path, const LabelImage& labels) {
  WritePngPalette(path, labels, LabelPalette());
}

// ---------------------------------------------------------------- Sequence

Sequence Sequence::Open(const std::string& dir_in) {
  std::string dir = dir_in;
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  std::error_code ec;
  GEOSEM_CHECK(fs::is_directory(dir, ec), dir, ": sequence folder does not exist");
  Sequence s;
  s.dir_ = dir;
  s.name_ = fs::path(dir).filename().string();
  const size_t us = s.name_.rfind('_');
  if (us != std::string::npos && us + 1 < s.name_.size()) {
    const std::string env = s.name_.substr(0, us);
    const auto& envs = Environments();
    if (std::find(envs.begin(), envs.end(), env) != envs.end()) {
      s.env_ = env;
      s.scene_ = s.name_.substr(us + 1);
    }
  }
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    int k;
    if (!e.is_directory(ec) || !ParseCamDir(e.path().filename().string(), &k)) continue;
    std::set<int> frames;
    for (const auto& f : fs::directory_iterator(e.path(), ec)) {
      int frame;
      if (f.is_regular_file(ec) && ParseFrameFile(f.path().filename().string(), k, &frame)) frames.insert(frame);
    }
    s.cams_.emplace_back(k, std::vector<int>(frames.begin(), frames.end()));
  }
  GEOSEM_CHECK(!ec, dir, ": cannot list folder (", ec.message(), ")");
  GEOSEM_CHECK(!s.cams_.empty(), dir, ": not a sequence folder (no vcam_<k> subfolder)");
  std::sort(s.cams_.begin(), s.cams_.end());
  return s;
}

std::string Sequence::root() const {
  const fs::path parent = fs::path(dir_).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

std::vector<int> Sequence::cameras() const {
  std::vector<int> out;
  for (const auto& c : cams_) out.push_back(c.first);
  return out;
}

std::vector<int> Sequence::frames(int cam) const {
  for (const auto& c : cams_)
    if (c.first == cam) return c.second;
  return {};
}

std::vector<int> Sequence::frames() const {
  std::set<int> all;
  for (const auto& c : cams_) all.insert(c.second.begin(), c.second.end());
  return std::vector<int>(all.begin(), all.end());
}

std::vector<std::pair<int, int>> Sequence::StereoPairs() const {
  std::vector<std::pair<int, int>> out;
  const std::vector<int> cams = cameras();
  for (int k : cams)
    if (k % 2 == 0 && std::binary_search(cams.begin(), cams.end(), k + 1)) out.emplace_back(k, k + 1);
  return out;
}

bool Sequence::Has(int cam, int frame, const char* suffix) const {
  std::error_code ec;
  return fs::is_regular_file(Path(cam, frame, suffix), ec);
}

View Sequence::LoadView(int cam, int frame, const ViewParts& parts) const {
  View v;
  v.cam = cam;
  v.frame = frame;
  const std::string image_path = Path(cam, frame, kImageSuffix);
  GEOSEM_CHECK(Has(cam, frame, kImageSuffix), image_path, ": missing (the image gives the frame's size)");
  int w = 0, h = 0;
  if (parts.rgb) {
    v.rgb = ReadPngRgb(image_path);
    w = v.rgb.width(), h = v.rgb.height();
  } else {
    ReadPngSize(image_path, &w, &h);
  }
  const CamFile cf = ReadCamTxt(Path(cam, frame, kCamSuffix), w, h);
  v.camera = cf.camera;
  v.cam_from_world = cf.cam_from_world;
  if (parts.labels && Has(cam, frame, kLabelSuffix)) {
    const std::string p = Path(cam, frame, kLabelSuffix);
    v.labels = ReadLabelPng(p);
    if (!v.labels.SameSize(w, h)) {
      // Which file is wrong: when the depth file fits the labels' size, it is the image.
      std::error_code ec;
      const std::string dp = Path(cam, frame, kDepthSuffix);
      const auto dsize = Has(cam, frame, kDepthSuffix) ? fs::file_size(dp, ec) : 0;
      const bool image_odd = !ec && dsize == static_cast<uintmax_t>(v.labels.width()) * v.labels.height() * 4;
      if (image_odd)
        Fail(image_path, ": image is ", w, "x", h, " but its label image and depth map are ", v.labels.width(), "x",
             v.labels.height(), " (", p, ", ", dp, "): the image is the odd one out");
      Fail(p, ": label image is ", v.labels.width(), "x", v.labels.height(), ", expected ", w, "x", h, " like ",
           image_path);
    }
  }
  if (parts.depth && Has(cam, frame, kDepthSuffix)) {
    const std::string p = Path(cam, frame, kDepthSuffix);
    try {
      v.depth = ReadDmap(p, w, h);
    } catch (const Error& e) {
      Fail(e.what(), " (size from ", image_path, ")");
    }
  }
  return v;
}

StereoFrame Sequence::LoadStereo(int left_cam, int frame, const ViewParts& parts,
                                 const ViewParts* right_parts) const {
  GEOSEM_CHECK(left_cam >= 0 && left_cam % 2 == 0, dir_, ": stereo pairs start at an even camera, got vcam_",
               left_cam);
  const auto cams = cameras();
  GEOSEM_CHECK(std::binary_search(cams.begin(), cams.end(), left_cam) &&
                   std::binary_search(cams.begin(), cams.end(), left_cam + 1),
               dir_, ": stereo pair (vcam_", left_cam, ", vcam_", left_cam + 1, ") is not in the sequence");
  StereoFrame s;
  s.left = LoadView(left_cam, frame, parts);
  s.right = LoadView(left_cam + 1, frame, right_parts ? *right_parts : parts);
  GEOSEM_CHECK(s.left.camera.width == s.right.camera.width && s.left.camera.height == s.right.camera.height,
               Path(left_cam, frame, kImageSuffix), " (left) is ", s.left.camera.width, "x", s.left.camera.height,
               " but ", Path(left_cam + 1, frame, kImageSuffix), " (right) is ", s.right.camera.width, "x",
               s.right.camera.height, ": the two images of a stereo pair have one size");
  // The pair's geometry is a property of the two _cam.txt files: named there, not on the image.
  const std::string problem = StereoBaselineProblem(s.left.cam_from_world, s.right.cam_from_world);
  GEOSEM_CHECK(problem.empty(), Path(left_cam + 1, frame, kCamSuffix), " (with ", Path(left_cam, frame, kCamSuffix),
               "): ", problem);
  return s;
}

// ---------------------------------------------------------------- Dataset

Dataset Dataset::Open(const std::string& root_in) {
  std::string root = root_in;
  while (root.size() > 1 && root.back() == '/') root.pop_back();
  std::error_code ec;
  GEOSEM_CHECK(fs::is_directory(root, ec), root, ": dataset folder does not exist");
  Dataset d;
  d.root_ = root;
  std::vector<std::string> dirs;
  for (const auto& e : fs::directory_iterator(root, ec))
    if (e.is_directory(ec) && HasCamDirs(e.path().string())) dirs.push_back(e.path().string());
  std::sort(dirs.begin(), dirs.end());
  for (const auto& dir : dirs) d.sequences_.push_back(Sequence::Open(dir));
  GEOSEM_CHECK(!d.sequences_.empty(), root,
               ": not a dataset folder (no <env>_<scene> subfolder with vcam_<k> folders)");
  return d;
}

std::vector<std::string> Dataset::gt_scenes() const {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root_, ec)) {
    const std::string n = e.path().filename().string();
    const std::string pre = "model_10mm_", post = ".ply";
    if (e.is_regular_file(ec) && n.size() > pre.size() + post.size() && n.rfind(pre, 0) == 0 &&
        n.compare(n.size() - post.size(), post.size(), post) == 0)
      out.push_back(n.substr(pre.size(), n.size() - pre.size() - post.size()));
  }
  std::sort(out.begin(), out.end());
  return out;
}

// ---------------------------------------------------------------- CheckDataset

namespace {

// Runs `f`; a geosem::Error becomes a problem (messages already start with the file name).
template <typename F>
bool Try(CheckReport* report, const std::string& file, F&& f) {
  try {
    f();
    return true;
  } catch (const Error& e) {
    const std::string msg = e.what();
    report->problems.push_back(msg.rfind(file, 0) == 0 ? msg : file + ": " + msg);
  } catch (const std::exception& e) {
    report->problems.push_back(file + ": " + e.what());
  }
  return false;
}

void CheckFrame(const Sequence& seq, int cam, int frame, CheckReport* report) {
  const char* suffixes[] = {kImageSuffix, kLabelSuffix, kCamSuffix, kDepthSuffix};
  for (const char* s : suffixes)
    if (!seq.Has(cam, frame, s)) report->problems.push_back(seq.Path(cam, frame, s) + ": missing");

  int w = 0, h = 0;
  const std::string image_path = seq.Path(cam, frame, kImageSuffix);
  bool have_size = false;
  if (seq.Has(cam, frame, kImageSuffix)) {
    ++report->files_checked;
    have_size = Try(report, image_path, [&] {
      const ImageRgb rgb = ReadPngRgb(image_path);
      w = rgb.width(), h = rgb.height();
    });
  }
  if (seq.Has(cam, frame, kLabelSuffix)) {
    ++report->files_checked;
    const std::string p = seq.Path(cam, frame, kLabelSuffix);
    Try(report, p, [&] {
      const LabelImage labels = ReadLabelPng(p);
      if (have_size && !labels.SameSize(w, h))
        Fail(p, ": label image is ", labels.width(), "x", labels.height(), ", image is ", w, "x", h);
    });
  }
  if (seq.Has(cam, frame, kCamSuffix)) {
    ++report->files_checked;
    const std::string p = seq.Path(cam, frame, kCamSuffix);
    Try(report, p, [&] { ReadCamTxt(p, have_size ? w : 1, have_size ? h : 1); });
  }
  if (seq.Has(cam, frame, kDepthSuffix)) {
    ++report->files_checked;
    const std::string p = seq.Path(cam, frame, kDepthSuffix);
    if (have_size) {
      Try(report, p, [&] { ReadDmap(p, w, h, DepthRole::kGroundTruth); });
    } else {
      report->problems.push_back(p + ": not checked (no readable image gives its size)");
    }
  }
}

void CheckGtModel(const std::string& path, CheckReport* report) {
  ++report->files_checked;
  Try(report, path, [&] {
    const PointCloud cloud = ReadPlyPointCloud(path);
    if (cloud.points.empty()) Fail(path, ": GT model has no points");
    if (cloud.labels.empty()) Fail(path, ": GT model has no label property (scalar_s, label or class)");
    ValidateClassIds(cloud.labels, path, "point labels");
    for (const auto& p : cloud.points)
      if (!p.allFinite()) Fail(path, ": GT model has non-finite coordinates");
  });
}

}  // namespace

CheckReport CheckDataset(const std::string& path, bool show_progress) {
  CheckReport report;
  std::vector<Sequence> seqs;
  bool is_root = false;
  std::string root;
  if (HasCamDirs(path)) {
    seqs.push_back(Sequence::Open(path));
    root = seqs.back().root();
  } else {
    Dataset d = Dataset::Open(path);
    seqs = d.sequences();
    root = d.root();
    is_root = true;
  }
  report.sequences = seqs.size();
  size_t total = 0;
  for (const auto& s : seqs)
    for (int cam : s.cameras()) total += s.frames(cam).size();
  report.images = total;
  Progress progress("check", total, "images", show_progress);
  std::set<std::string> models;
  struct Task {
    const Sequence* seq;
    int cam, frame;
  };
  std::vector<Task> tasks;
  for (const Sequence& seq : seqs) {
    report.frames += seq.frames().size();
    if (seq.frames().empty()) report.problems.push_back(seq.dir() + ": no frames (its vcam_<k> folders are empty)");
    try {
      VerifyIfGeosemFolder(seq.dir(), "sequence");
    } catch (const Error& e) {
      report.problems.push_back(e.what());
    }
    // Each stereo partner should have the same frames.
    for (const auto& [l, r] : seq.StereoPairs()) {
      const auto fl = seq.frames(l), fr = seq.frames(r);
      for (int f : fl)
        if (!std::binary_search(fr.begin(), fr.end(), f))
          report.problems.push_back(seq.dir() + "/vcam_" + std::to_string(r) + ": frame " + std::to_string(f) +
                                    " missing (vcam_" + std::to_string(l) + " has it)");
      for (int f : fr)
        if (!std::binary_search(fl.begin(), fl.end(), f))
          report.problems.push_back(seq.dir() + "/vcam_" + std::to_string(l) + ": frame " + std::to_string(f) +
                                    " missing (vcam_" + std::to_string(r) + " has it)");
    }
    for (int cam : seq.cameras())
      for (int frame : seq.frames(cam)) tasks.push_back({&seq, cam, frame});
    // Each stereo pair's poses: the same rule as LoadStereo (a forward or vertical baseline).
    for (const auto& [l, r] : seq.StereoPairs())
      for (int f : seq.frames(l)) {
        if (!seq.Has(l, f, kCamSuffix) || !seq.Has(r, f, kCamSuffix)) continue;
        try {
          const CamFile a = ReadCamTxt(seq.Path(l, f, kCamSuffix), 1, 1);
          const CamFile b = ReadCamTxt(seq.Path(r, f, kCamSuffix), 1, 1);
          const std::string problem = StereoBaselineProblem(a.cam_from_world, b.cam_from_world);
          if (!problem.empty())
            report.problems.push_back(seq.Path(r, f, kCamSuffix) + " (with " + seq.Path(l, f, kCamSuffix) + "): " + problem);
        } catch (const Error&) {
          // A file that does not read is reported by CheckFrame.
        }
      }
    if (!seq.scene().empty()) {
      const std::string model = GtModelPath(root, seq.scene());
      if (FileExists(model)) models.insert(model);
      else if (is_root) report.problems.push_back(model + ": missing (GT model of " + seq.name() + ")");
    }
  }
  // Frames are checked in parallel; each writes its own report, merged in order afterwards so
  // the problem list does not depend on thread timing.
  std::vector<CheckReport> parts(tasks.size());
  // At most 8 threads, all cores below that.
  ParallelFor(tasks.size(), std::min(ResolveThreads(0), 8), 1, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) {
      try {
        CheckFrame(*tasks[i].seq, tasks[i].cam, tasks[i].frame, &parts[i]);
      } catch (...) {
        parts[i].problems.push_back(tasks[i].seq->Path(tasks[i].cam, tasks[i].frame, kImageSuffix) +
                                    ": unexpected failure while checking this frame");
      }
      progress.Advance();
    }
  });
  for (auto& p : parts) {
    report.files_checked += p.files_checked;
    report.problems.insert(report.problems.end(), p.problems.begin(), p.problems.end());
  }
  progress.Finish();
  if (is_root)
    for (const auto& scene : Dataset::Open(root).gt_scenes()) models.insert(GtModelPath(root, scene));
  for (const auto& m : models) CheckGtModel(m, &report);
  return report;
}

}  // namespace geosem::io
