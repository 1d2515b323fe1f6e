// The 3DRMS 2018 dataset layout, read and written exactly (../shared/DESIGN.md):
//
//   <root>/<env>_<scene>/vcam_<k>/vcam_<k>_f<NNNNN>_undist.png   RGB
//                                 vcam_<k>_f<NNNNN>_gtr.png      palette PNG of class ids
//                                 vcam_<k>_f<NNNNN>_cam.txt      "fx fy cx cy qw qx qy qz tx ty tz"
//                                 vcam_<k>_f<NNNNN>_dmap.bin     HxW float32 big-endian, column-major
//   <root>/model_10mm_<scene>.ply                                GT cloud, label in `scalar_s`
//
// Stages write their outputs in the same layout (stereo: `_dmap.bin`; network: `_sem.png`, a
// palette PNG like `_gtr.png`), so a prediction folder opens as a Sequence too.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "geosem/core/camera.h"
#include "geosem/core/frame.h"
#include "geosem/core/image.h"
#include "geosem/core/pose.h"

namespace geosem::io {

// File-name suffixes of one frame's files.
inline constexpr const char* kImageSuffix = "_undist.png";
inline constexpr const char* kLabelSuffix = "_gtr.png";
inline constexpr const char* kCamSuffix = "_cam.txt";
inline constexpr const char* kDepthSuffix = "_dmap.bin";
inline constexpr const char* kPredLabelSuffix = "_sem.png";

// The five lighting environments of 3DRMS 2018.
const std::vector<std::string>& Environments();
// Throws geosem::Error listing the valid names unless `env` is one of them.
void CheckEnvironment(const std::string& env);

// "vcam_3_f00012"
std::string FrameStem(int cam, int frame);
// "<seq_dir>/vcam_<cam>/vcam_<cam>_f<NNNNN><suffix>"
std::string FramePath(const std::string& seq_dir, int cam, int frame, const char* suffix);
// "<root>/model_10mm_<scene>.ply"
std::string GtModelPath(const std::string& root, const std::string& scene);

// _cam.txt: intrinsics + cam_from_world. The file has no image size: pass the size of the
// matching image. Throws on a wrong count of numbers, non-finite values, non-positive focal
// lengths or a non-unit quaternion (|q| off by more than 1e-3).
struct CamFile {
  PinholeCamera camera;
  Rigid3d cam_from_world;
};
CamFile ReadCamTxt(const std::string& path, int width, int height);
void WriteCamTxt(const std::string& path, const PinholeCamera& camera, const Rigid3d& cam_from_world);

// _dmap.bin: width*height float32, big-endian, column-major (Fortran order). The size comes from
// the matching image; a file of another size is an error naming both sizes.
//
// The one validation policy for depth maps (every reader: check, fuse, run, eval, train, report):
//   - a depth value is metres along the optical axis; 0 means "no depth";
//   - ground truth (DepthRole::kGroundTruth: a sequence's own _dmap.bin): every value must be
//     finite and >= 0;
//   - predictions (DepthRole::kPrediction: stereo / network / filtered outputs, caches): NaN and
//     +inf also mean "no depth", but negative values are refused, and so is a map whose every
//     value is NaN or infinite (not a depth map);
//   - for both: when most non-zero values are implausible for metres (non-finite, above 1e4 or
//     below 1e-6 in magnitude), the file is refused as "looks byte-swapped (little-endian) or of
//     another layout", which is what such files are.
enum class DepthRole { kGroundTruth, kPrediction };
DepthImage ReadDmap(const std::string& path, int width, int height, DepthRole role = DepthRole::kGroundTruth);
// The policy above on a decoded map (ReadDmap applies it); throws geosem::Error naming `path`.
void ValidateDepth(const DepthImage& depth, const std::string& path, DepthRole role);
void WriteDmap(const std::string& path, const DepthImage& depth);

// Per-pixel uncertainty maps, in the _dmap.bin format (docs/net.md, "How sure the network is"):
//   _dsigma.bin        the network's expected absolute depth error (m); 0 where there is no depth
//   _sconf.bin         the confidence of the predicted class (its softmax probability, 0..1)
//   _dsigma_stereo.bin / _dsigma_flip.bin   the baselines (eval/uncertainty_metrics.h): pixels to
//                      the nearest stereo pixel; |depth - depth of the mirrored pass| (m)
// Every value must be finite and >= 0 (a confidence also <= 1); a file of another size, with NaN,
// inf or a negative value is one geosem::Error naming the file, the pixel and the value.
inline constexpr const char* kDepthSigmaSuffix = "_dsigma.bin";
inline constexpr const char* kClassConfidenceSuffix = "_sconf.bin";
inline constexpr const char* kDepthSigmaStereoSuffix = "_dsigma_stereo.bin";
inline constexpr const char* kDepthSigmaFlipSuffix = "_dsigma_flip.bin";
enum class UncertaintyKind { kDepthSigma, kConfidence };
ImageF ReadUncertaintyMap(const std::string& path, int width, int height, UncertaintyKind kind);
// The same policy on a map in memory (fuse checks what it is given); throws naming `where`.
void ValidateUncertaintyMap(const ImageF& map, const std::string& where, UncertaintyKind kind);

// _gtr.png / _sem.png: palette PNG whose indices are class ids (raw: real 2017 data has id 11;
// map with ClassTable::ToChallengeId where the challenge does).
// The one policy for label images (every reader, check included): a palette PNG (indices are
// ids) or an 8-bit gray PNG (values are ids), ids 0..11 (10 and 11 are raw Background ids of the
// real 2017 data); RGB / 16-bit PNGs and ids above 11 are refused, naming the ids found.
LabelImage ReadLabelPng(const std::string& path);
// Throws geosem::Error naming `path` and the offending ids when a label is above 11.
void ValidateLabels(const LabelImage& labels, const std::string& path);
// The same rule for any list of class ids (PLY vertex / face labels: meshes, GT clouds); `what`
// names the property, e.g. "vertex label".
void ValidateClassIds(const std::vector<uint8_t>& ids, const std::string& path, const std::string& what);
// The palette WriteLabelPng writes: ClassTable colours at ids 0..9, padded to 12 entries so that
// raw ids up to 11 (real 2017 data) are valid; ids 10 and 11 get the Background colour.
std::vector<Rgb8> LabelPalette();
// Writes a palette PNG whose palette holds the ClassTable colours at their ids.
void WriteLabelPng(const std::string& path, const LabelImage& labels);

// The frame types (View, StereoFrame) live in core/frame.h; aliases keep View working.
using geosem::StereoFrame;
using geosem::View;

struct ViewParts {
  bool rgb = true;
  bool labels = true;  // loaded if the file exists
  bool depth = true;   // loaded if the file exists
};

// One sequence folder (<env>_<scene>, or any folder with vcam_<k>/ subfolders).
class Sequence {
 public:
  // Scans `dir` for vcam_<k>/ folders and their frames. Throws if `dir` does not exist or has no
  // vcam_<k> folder.
  static Sequence Open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const std::string& name() const { return name_; }    // folder name, e.g. "clear_0001"
  const std::string& env() const { return env_; }      // "clear", or "" if the name has no env
  const std::string& scene() const { return scene_; }  // "0001", or ""
  std::string root() const;                            // parent folder (holds model_10mm_*.ply)

  std::vector<int> cameras() const;       // sorted camera indices k with a vcam_k folder
  std::vector<int> frames(int cam) const; // sorted frame numbers with any file for `cam`
  std::vector<int> frames() const;        // union over all cameras
  // Stereo pairs (2i, 2i+1) whose two cameras both exist.
  std::vector<std::pair<int, int>> StereoPairs() const;

  std::string Path(int cam, int frame, const char* suffix) const { return FramePath(dir_, cam, frame, suffix); }
  bool Has(int cam, int frame, const char* suffix) const;

  // Loads one view: image size from _undist.png, camera from _cam.txt, and the optional parts.
  View LoadView(int cam, int frame, const ViewParts& parts = {}) const;
  // `right_parts` (null: `parts`) selects what is loaded of the right view.
  StereoFrame LoadStereo(int left_cam, int frame, const ViewParts& parts = {},
                         const ViewParts* right_parts = nullptr) const;

 private:
  std::string dir_, name_, env_, scene_;
  std::vector<std::pair<int, std::vector<int>>> cams_;  // (k, sorted frames)
};

// A dataset root holding sequence folders and GT models.
class Dataset {
 public:
  static Dataset Open(const std::string& root);
  const std::string& root() const { return root_; }
  const std::vector<Sequence>& sequences() const { return sequences_; }
  // Scenes whose model_10mm_<scene>.ply exists.
  std::vector<std::string> gt_scenes() const;

 private:
  std::string root_;
  std::vector<Sequence> sequences_;
};

// Reads every file of a dataset (a root or a single sequence folder) and reports each problem
// as "<file>: <what is wrong>". Checks, through the same readers every command uses: every frame
// has all four files, the image decodes, the label image follows ReadLabelPng's policy at the
// image's size, the cam.txt parses with a unit quaternion, the dmap has the image's size and
// follows ReadDmap's ground-truth policy, each GT model parses with labels 0..11, every sequence
// has at least one frame, and a folder written by geosem (synth) matches its manifest
// (io/run_folder.h).
struct CheckReport {
  size_t files_checked = 0;
  size_t sequences = 0;
  size_t frames = 0;  // distinct frame numbers (rig positions), summed over sequences
  size_t images = 0;  // (camera, frame) pairs checked
  std::vector<std::string> problems;
};
CheckReport CheckDataset(const std::string& path, bool show_progress = true);

}  // namespace geosem::io
