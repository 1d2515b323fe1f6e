#include "geosem/mapexp/mapexp.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "geosem/io/run_layout.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/eval/class_colors.h"
#include "geosem/eval/mesh_eval.h"
#include "geosem/eval/point_index.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/io/run_folder.h"
#include "geosem/mesh/mesher.h"
#ifdef GEOSEM_HAVE_TORCH
#include "geosem/net/model_file.h"
#include "geosem/pipeline/run_options.h"
#endif
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/sequence_source.h"
#include "geosem/stereo/raw_depth.h"
#include "geosem/synth/synth.h"

namespace geosem::mapexp {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// One frame's inputs, computed once: what every setting fuses.
// A frame as Perception saw it once (network depth, labels and probabilities, SGBM as
// raw_depth, the GT), plus ELAS when a setting needs it; every setting filters and fuses it.
struct CachedFrame {
  pipeline::PerceivedFrame net;
  DepthImage elas;
};

struct Setting {
  std::string name;
  std::string depth = "net";   // net | sgbm | elas | gt
  std::string labels = "net";  // net | gt
  std::string filter = "gradient";
  double max_range = 5.0;
  double voxel = 0.03;
  double gradient = -1;    // -1: the experiment's --gradient
  int erosion_radius = -1; // -1: the experiment's --erosion-radius
  double min_weight = -1;  // -1: the experiment's --min-weight
  int support = -1;        // -1: the experiment's --stereo-support; 0 / 1
  double agree = 0;        // stereo-agreement filter: max relative disagreement (0 = off)
  std::string agree_source = "sgbm";  // sgbm | elas: the stereo the network depth is checked against
  std::string weighting = "none";     // the uncertainty weighting (run_options.h's names)
  double sigma_ref = 0.03;
  bool Support(const ExperimentOptions& a) const { return support >= 0 ? support == 1 : a.stereo_support; }
  double Gradient(const ExperimentOptions& a) const { return gradient >= 0 ? gradient : a.gradient; }
  int Radius(const ExperimentOptions& a) const { return erosion_radius >= 0 ? erosion_radius : a.erosion_radius; }
  double MinWeight(const ExperimentOptions& a) const { return min_weight >= 0 ? min_weight : a.fusion.min_weight; }
  std::string Key(const ExperimentOptions& a) const {
    std::ostringstream os;
    os << "depth=" << depth << " labels=" << labels << " filter=" << filter << " range=0.5," << max_range
       << " voxel=" << voxel << " gradient=" << Gradient(a) << " erosion=" << Radius(a)
       << " min_weight=" << MinWeight(a) << " support=" << Support(a) << " frames=" << a.frames
       << " pairs=" << a.pairs.size() << " model=" << a.model_id << " full_res_raw=" << a.net.full_res_raw
       << " flip_average=" << a.net.flip_average;
    if (!a.net.no_fold_batchnorm) os << " bn_folded=1";  // the network's arithmetic (cached results before it differ)
    if (!a.net_work_size.empty()) os << " net_work_size=" << a.net_work_size;
    // The network's stereo input, where a flag overrides the model's (the model id covers its own).
    if (!a.net.network_sgbm_mode.empty() || a.net.network_gray || a.net.network_color)
      os << " sgbm_mode=" << (a.net.network_sgbm_mode.empty() ? "model" : a.net.network_sgbm_mode)
         << " gray=" << a.net.network_gray << (a.net.network_color ? " color=1" : "");
    if (agree > 0) os << " agree=" << agree << " agree_source=" << agree_source;
    if (weighting != "none") os << " weighting=" << weighting << " sigma_ref=" << sigma_ref;
    return os.str();
  }
};

// What identifies the model in a setting's key: its size and CRC-32, so that finished settings of
// another model in the same folder are recomputed, not reused.
std::string ModelId(const std::string& model) {
#ifdef GEOSEM_HAVE_TORCH
  const std::string path = model.empty() ? net::DefaultModelPath() : model;
#else
  const std::string path = model;
#endif
  if (path.empty() || !FileExists(path)) return model;
  return std::to_string(fs::file_size(path)) + "/crc32:" + std::to_string(io::FileCrc32(path));
}

class Experiment {
 public:
  explicit Experiment(const ExperimentOptions& a) : a_(a) {
    GEOSEM_CHECK(!a.out.empty(), "--out is required");
    a_.model_id = ModelId(a.net.model);
    GEOSEM_CHECK(a.frames >= 1 && a.frames <= 200, "--frames must be in 1..200, got ", a.frames);
    {
      // The experiment folder holds rendered data, per-setting results and tables: never on an
      // input, never with a link inside it (a link at OUT/data would carry the re-render's removal
      // of OUT/data/<sequence> into a user's dataset).
      OutputGuard guard;
      if (!a.sequence.empty()) guard.InputFolder(a.sequence, "--sequence");
      if (!a.net.model.empty()) guard.InputFile(a.net.model, "--model");
      guard.OutputFolder(a.out, "--out");
      guard.Check();
      if (FileExists(a.out)) io::RefuseLinksBelow(a.out, "--out");
    }
    EnsureDirectory(a.out + "/runs");
    seq_dir_ = a.sequence.empty() ? EnsureData() : a.sequence;
    seq_.emplace(io::Sequence::Open(seq_dir_));
    gt_path_ = io::GtModelPath(seq_->root(), seq_->scene());
    GEOSEM_CHECK(FileExists(gt_path_), gt_path_, ": GT cloud missing (needed by every experiment)");
  }

  // The result of one setting: from DIR/runs/<name>.json when its key matches, else computed.
  json Run(const Setting& s) {
    const std::string path = a_.out + "/runs/" + s.name + ".json";
    if (FileExists(path)) {
      try {
        json j = json::parse(ReadFileText(path));
        if (j.value("key", "") == s.Key(a_)) return j;
      } catch (const std::exception&) {
      }  // unreadable or stale: recomputed
    }
    const bool agree_elas = s.depth == "net" && s.agree > 0 && s.agree_source == "elas";
    LoadFrames(s.depth == "elas" || agree_elas);
    filter::DepthFilterOptions filter = filter::DepthFilterOptions::Preset(s.filter, s.Gradient(a_), s.Radius(a_));
    filter.require_stereo_support = s.Support(a_) && s.depth == "net";
    if (s.depth == "net") filter.max_stereo_disagreement = s.agree;
    pipeline::SemanticMapperOptions o;
    o.integrate.max_range = s.max_range;
    o.map.voxel_size = s.voxel;
    o.min_weight = s.MinWeight(a_);
    {
      DepthWeighting range;
      pipeline::ParseWeighting(s.weighting, &range, &o.uncertainty_weighting.mode);
      o.uncertainty_weighting.sigma_ref = s.sigma_ref;
    }
    const pipeline::UncertaintyWeightOptions& uw = o.uncertainty_weighting;
    GEOSEM_CHECK(!uw.NeedsDepthSigma() || have_sigma_, s.name, ": --weighting ", s.weighting,
                 " needs a model with the uncertainty head (--model)");
    pipeline::SemanticMapper m(o);
    Stopwatch fuse_watch;
    const DepthImage no_stereo;
    for (const CachedFrame& c : frames_) {
      const pipeline::PerceivedFrame& n = c.net;
      pipeline::PerceivedFrame f;
      f.where = n.where;
      f.camera = n.camera;
      f.cam_from_world = n.cam_from_world;
      f.depth = s.depth == "net" ? n.depth : s.depth == "sgbm" ? n.raw_depth : s.depth == "elas" ? c.elas : n.gt_depth;
      if (s.depth == "net") {
        if (uw.NeedsDepthSigma()) f.depth_sigma = n.depth_sigma;
        if (uw.NeedsStereo()) f.raw_depth = n.raw_depth;
      }
      if (s.labels == "net") {
        f.scores = n.scores;
        f.labels = n.labels;
        if (uw.NeedsConfidence()) f.class_confidence = n.class_confidence;
      } else {
        f.labels = n.gt_labels;
      }
      const DepthImage* stereo = s.depth != "net" ? &no_stereo : agree_elas ? &c.elas : &n.raw_depth;
      pipeline::FinishFrame(&f, filter, stereo, m.map().class_ids());
      m.Integrate(f);
    }
    const TriangleMesh mesh = m.Finish();
    const double fuse_ms = fuse_watch.ElapsedMs();
    GEOSEM_CHECK(mesh.num_faces() > 0, s.name, ": the map has no surface");
    const TriangleMesh sub = MakeSubmissionMesh(mesh);
    const PointCloud& gt = Gt();
    eval::EvalMeshOptions eo;
    eo.mesh_name = s.name;
    eo.gt_name = gt_path_;
    const eval::MeshEvalReport rep = eval::EvaluateMesh(gt, sub, eo);
    json j;
    j["key"] = s.Key(a_);
    j["name"] = s.name;
    j["setting"] = {{"depth", s.depth},          {"labels", s.labels},
                    {"filter", s.filter},        {"range_m", {0.5, s.max_range}},
                    {"voxel_m", s.voxel},        {"gradient", s.Gradient(a_)},
                    {"erosion_radius", s.Radius(a_)}, {"min_weight", s.MinWeight(a_)},
                    {"stereo_support", s.Support(a_)}, {"stereo_agreement", s.agree},
                    {"agreement_source", s.agree_source}, {"weighting", s.weighting},
                    {"sigma_ref_m", s.sigma_ref}};
    const json e = eval::ReportToJson(rep);
    j["table4"] = e["table4"];
    j["rdms"] = e["rdms"];
    if (e.contains("table5")) {
      json t5 = e["table5"];
      for (const char* part : {"full", "cropped"})
        if (t5.contains(part)) t5[part].erase("confusion");
      j["table5"] = t5;
    }
    j["mesh_faces"] = mesh.num_faces();
    j["submission_faces"] = sub.num_faces();
    j["vertex_label_agreement"] = VertexLabelAgreement(sub, gt);
    j["fuse_ms"] = fuse_ms;
    j["frames"] = frames_.size();
    io::run_layout::WriteJson(path, j);
    return j;
  }

  const std::string& sequence_dir() const { return seq_dir_; }
  const io::Sequence& sequence() const { return *seq_; }
  const ExperimentOptions& args() const { return a_; }

 private:
  std::string EnsureData() {
    synth::SynthOptions so;
    so.scene = a_.scene;
    so.env = a_.env;
    so.frames = a_.frames;
    so.show_progress = !a_.quiet;
    const std::string root = a_.out + "/data";
    const std::string dir = root + "/" + so.SequenceName();
    const std::string stamp = root + "/.complete-" + so.SequenceName() + "-" + std::to_string(a_.frames);
    if (!FileExists(stamp)) {
      if (!a_.quiet)
        std::fprintf(stderr, "[experiment] rendering scene %04d (%s, %d rig positions) into %s\n", a_.scene,
                     a_.env.c_str(), a_.frames, root.c_str());
      std::error_code ec;
      fs::remove_all(dir, ec);
      synth::WriteSyntheticDataset(root, so);
      WriteFileAtomic(stamp, "ok\n", 3);
    }
    return dir;
  }

  const PointCloud& Gt() {
    if (!gt_) gt_ = io::ReadPlyPointCloud(gt_path_);
    return *gt_;
  }

  // Fraction of submission vertices whose label equals the label of the nearest GT point.
  double VertexLabelAgreement(TriangleMesh sub, const PointCloud& gt) {
    if (!gt_index_) gt_index_ = std::make_unique<eval::PointIndex>(gt.points);
    if (sub.vertex_labels.empty() && sub.face_labels.empty()) eval::LabelsFromClassColors(&sub, "submission");
    if (sub.vertex_labels.empty() && sub.face_labels.empty()) return NAN;
    // Submission meshes carry face labels; a vertex takes the label of the first face using it.
    std::vector<uint8_t> vl(sub.num_vertices(), 0);
    if (!sub.vertex_labels.empty()) {
      vl = sub.vertex_labels;
    } else {
      for (size_t f = 0; f < sub.faces.size(); ++f)
        for (int k = 0; k < 3; ++k)
          if (!vl[sub.faces[f][k]]) vl[sub.faces[f][k]] = sub.face_labels[f];
    }
    const std::vector<int64_t> nn = gt_index_->NearestIndices(sub.vertices);
    size_t ok = 0, n = 0;
    for (size_t i = 0; i < nn.size(); ++i) {
      if (!vl[i] || nn[i] < 0) continue;
      ++n;
      ok += ClassTable::ToChallengeId(gt.labels[nn[i]]) == vl[i];
    }
    return n ? static_cast<double>(ok) / n : NAN;
  }

  void LoadFrames(bool need_elas) {
    if (!frames_.empty() && (!need_elas || have_elas_)) return;
    const bool first = frames_.empty();
    pipeline::SequenceSourceOptions so;
    so.cams.clear();
    for (int p : a_.pairs) so.cams.push_back(2 * p);
    pipeline::SequenceSource src(*seq_, so);
    std::unique_ptr<pipeline::Perception> net;
    if (first) {
      pipeline::PerceptionOptions o = a_.net;  // network depth + probabilities, unfiltered
      o.net_work_width = a_.net_work_width;
      o.net_work_height = a_.net_work_height;
      o.filter = filter::DepthFilterOptions::Preset("none");
      // What the network knows about its error, for the uncertainty-weighted settings.
      o.class_confidence = true;
#ifdef GEOSEM_HAVE_TORCH
      o.uncertainty = net::ReadModelFileInfo(o.model.empty() ? net::DefaultModelPath() : o.model).config.HasUncertainty();
#endif
      have_sigma_ = o.uncertainty;
      net = std::make_unique<pipeline::Perception>(o, TsdfMapOptions().class_ids);
    }
    stereo::RawDepthOptions elas;
    elas.method = "elas";
    Progress progress(first ? "experiment: stereo + network" : "experiment: ELAS", src.size(), "pairs", !a_.quiet);
    size_t i = 0;
    pipeline::FrameInput in;
    while (src.Next(&in)) {
      if (first) {
        CachedFrame f;
        if (need_elas) f.elas = stereo::ComputeRawDepth(in.pair, elas, in.where);
        f.net = net->Perceive(std::move(in.pair), in.where);
        f.net.fused_depth = DepthImage();  // unfiltered: each setting filters `depth` itself
        frames_.push_back(std::move(f));
      } else {
        frames_[i].elas = stereo::ComputeRawDepth(in.pair, elas, in.where);
      }
      ++i;
      progress.Advance();
    }
    progress.Finish();
    have_elas_ = have_elas_ || need_elas;
  }

  ExperimentOptions a_;
  std::string seq_dir_, gt_path_;
  std::optional<io::Sequence> seq_;
  std::optional<PointCloud> gt_;
  std::unique_ptr<eval::PointIndex> gt_index_;
  std::vector<CachedFrame> frames_;
  bool have_elas_ = false;
  bool have_sigma_ = false;
};

void WriteText(const std::string& path, const std::string& text) { WriteFileAtomic(path, text.data(), text.size()); }

double Get(const json& j, std::initializer_list<const char*> keys) {
  const json* p = &j;
  for (const char* k : keys) {
    if (!p->contains(k)) return NAN;
    p = &(*p)[k];
  }
  return p->is_number() ? p->get<double>() : NAN;
}

std::string Fmt(double v, const char* f = "%.3f") {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// The settings of Tables 4 and 5: filters x ranges with the network, and the depth baselines
// (GT labels, no filter, 5 m) that set the scale.
std::vector<Setting> TableSettings() {
  std::vector<Setting> s;
  for (const char* f : {"none", "gradient", "erosion"})
    for (double r : {5.0, 10.0}) {
      Setting x;
      x.filter = f;
      x.max_range = r;
      x.name = std::string("net_") + f + "_" + Fmt(r, "%.0f") + "m";
      s.push_back(x);
    }
  {  // geosem's addition: the gradient filter plus stereo agreement with an ELAS run (0.1)
    Setting x;
    x.agree = 0.1;
    x.agree_source = "elas";
    x.name = "net_gradient_elas_agreement_5m";
    s.push_back(x);
  }
  for (const char* d : {"gt", "elas", "sgbm"}) {
    Setting x;
    x.depth = d;
    x.labels = "gt";
    x.filter = "none";
    x.name = std::string(d) + "_depth_gt_labels_none_5m";
    s.push_back(x);
  }
  return s;
}

json RunAll(Experiment& e, const std::vector<Setting>& settings, const char* what) {
  json rows = json::array();
  Progress progress(std::string("experiment ") + what, settings.size(), "settings", !e.args().quiet);
  for (const Setting& s : settings) {
    rows.push_back(e.Run(s));
    progress.Advance();
  }
  progress.Finish();
  return rows;
}

double GtCompleteness(const json& rows, const char* part) {
  for (const auto& r : rows)
    if (r["name"] == "gt_depth_gt_labels_none_5m") return Get(r, {"table4", part, "gt_to_rec", "frac_below"});
  return NAN;
}

}  // namespace

std::string RunTable4(const ExperimentOptions& a) {
  Experiment e(a);
  const json rows = RunAll(e, TableSettings(), "table4");
  std::ostringstream md;
  md << "# Table 4: geometry of the fused mesh (" << e.sequence().name() << ", " << a.frames << " rig positions x "
     << a.pairs.size() << " pairs, 3 cm voxels)\n\n"
     << "Distances in metres between the 3DRMS submission mesh (faces labelled 1-8) and the GT cloud. "
     << "rec->GT: accuracy (mean distance, % of mesh points within 5 cm); GT->rec: completeness (mean distance, % of "
        "GT points within 5 cm; 'of GT depth' = that % over the same % for GT depth on the same frames). "
     << "3DRMS protocol: accuracy = 90 % quantile of rec->GT distances, completeness = % of GT points within 5 cm "
        "(after the 1 cm grid and crop). Cropped: z < 1 m.\n\n";
  for (const char* part : {"full", "cropped"}) {
    const double gtc = GtCompleteness(rows, part);
    md << "## " << (std::string(part) == "full" ? "Full scene" : "Cropped (z < 1 m)") << "\n\n"
       << "| setting | rec->GT mean | rec->GT % < 5 cm | GT->rec mean | GT->rec % < 5 cm | of GT depth |"
       << (std::string(part) == "full" ? " 3DRMS accuracy (m) | 3DRMS completeness | label agreement |" : "") << "\n"
       << "|---|---|---|---|---|---|" << (std::string(part) == "full" ? "---|---|---|" : "") << "\n";
    for (const auto& r : rows) {
      const double comp = Get(r, {"table4", part, "gt_to_rec", "frac_below"});
      md << "| " << r["name"].get<std::string>() << " | " << Fmt(Get(r, {"table4", part, "rec_to_gt", "mean"}))
         << " | " << Fmt(100 * Get(r, {"table4", part, "rec_to_gt", "frac_below"}), "%.1f")
         << " | " << Fmt(Get(r, {"table4", part, "gt_to_rec", "mean"})) << " | " << Fmt(100 * comp, "%.1f") << " | "
         << Fmt(100 * comp / gtc, "%.0f %%") << " |";
      if (std::string(part) == "full")
        md << " " << Fmt(Get(r, {"rdms", "accuracy_m"})) << " | " << Fmt(100 * Get(r, {"rdms", "completeness"}), "%.1f %%")
           << " | " << Fmt(100 * Get(r, {"vertex_label_agreement"}), "%.1f %%") << " |";
      md << "\n";
    }
    md << "\n";
  }
  json out = {{"sequence", e.sequence_dir()}, {"frames", a.frames}, {"pairs", a.pairs}, {"rows", rows}};
  io::run_layout::WriteJson(a.out + "/table4.json", out);
  WriteText(a.out + "/table4.md", md.str());
  return md.str();
}

std::string RunTable5(const ExperimentOptions& a) {
  Experiment e(a);
  const json rows = RunAll(e, TableSettings(), "table5");
  std::ostringstream md;
  md << "# Table 5: 3D semantics of the fused mesh (" << e.sequence().name() << ")\n\n"
     << "Every GT point takes the label of the nearest submission-mesh vertex (the paper's protocol); OA, mean "
        "class accuracy and mean IoU over classes 1-8. 'vertex agreement': fraction of mesh vertices whose label is "
        "the nearest GT point's.\n\n"
     << "| setting | OA full | mean acc. full | mIoU full | OA cropped | mean acc. cropped | mIoU cropped | vertex "
        "agreement |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows)
    md << "| " << r["name"].get<std::string>() << " | " << Fmt(Get(r, {"table5", "full", "overall_accuracy"}))
       << " | " << Fmt(Get(r, {"table5", "full", "mean_accuracy"})) << " | "
       << Fmt(Get(r, {"table5", "full", "mean_iou"})) << " | " << Fmt(Get(r, {"table5", "cropped", "overall_accuracy"}))
       << " | " << Fmt(Get(r, {"table5", "cropped", "mean_accuracy"})) << " | "
       << Fmt(Get(r, {"table5", "cropped", "mean_iou"})) << " | " << Fmt(Get(r, {"vertex_label_agreement"})) << " |\n";
  json out = {{"sequence", e.sequence_dir()}, {"frames", a.frames}, {"rows", rows}};
  io::run_layout::WriteJson(a.out + "/table5.json", out);
  WriteText(a.out + "/table5.md", md.str());
  return md.str();
}

bool HaveGnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

std::string RunFig5(const ExperimentOptions& a) {
  Experiment e(a);
  const std::vector<double> ranges = {2, 3, 4, 5, 7, 10, 15};
  std::vector<Setting> settings;
  for (const char* f : {"none", "gradient", "erosion"})
    for (double r : ranges) {
      Setting x;
      x.filter = f;
      x.max_range = r;
      x.name = std::string("net_") + f + "_" + Fmt(r, "%.0f") + "m";
      settings.push_back(x);
    }
  const json rows = RunAll(e, settings, "fig5");
  json curves = json::object();
  std::ostringstream dat, md;
  md << "# Fig. 5: completeness vs accuracy as the clipping range grows (" << e.sequence().name() << ")\n\n"
     << "| filter | max range (m) | accuracy: rec->GT % < 5 cm | completeness: GT->rec % < 5 cm | 3DRMS accuracy (m) |\n"
     << "|---|---|---|---|---|\n";
  for (const char* f : {"none", "gradient", "erosion"}) {
    json c = json::array();
    dat << "# filter " << f << "\n# range_m accuracy_pct completeness_pct rdms_accuracy_m\n";
    for (const auto& r : rows) {
      if (r["setting"]["filter"] != f) continue;
      const double rng = r["setting"]["range_m"][1].get<double>();
      const double acc = 100 * Get(r, {"table4", "full", "rec_to_gt", "frac_below"});
      const double comp = 100 * Get(r, {"table4", "full", "gt_to_rec", "frac_below"});
      const double racc = Get(r, {"rdms", "accuracy_m"});
      c.push_back({{"range_m", rng}, {"accuracy_pct_5cm", acc}, {"completeness_pct_5cm", comp}, {"rdms_accuracy_m", racc}});
      dat << rng << " " << acc << " " << comp << " " << racc << "\n";
      md << "| " << f << " | " << Fmt(rng, "%.0f") << " | " << Fmt(acc, "%.1f") << " | " << Fmt(comp, "%.1f") << " | "
         << Fmt(racc) << " |\n";
    }
    dat << "\n\n";
    curves[f] = c;
  }
  WriteText(a.out + "/fig5.dat", dat.str());
  json out = {{"sequence", e.sequence_dir()}, {"frames", a.frames}, {"curves", curves}};
  io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kFig5), out);
  if (HaveGnuplot()) {
    std::ostringstream gp;
    gp << "set terminal png size 800,600\nset output '" << a.out << "/fig5.png'\n"
       << "set title 'Completeness vs accuracy as the clipping range grows (labels: max range, m)'\n"
       << "set xlabel 'completeness: GT points within 5 cm (%)'\nset ylabel 'accuracy: mesh points within 5 cm of GT (%)'\n"
       << "set key bottom left\nset grid\n"
       << "plot '" << a.out << "/fig5.dat' index 0 using 3:2 with linespoints title 'no filter', "
       << "'' index 1 using 3:2 with linespoints title 'gradient', "
       << "'' index 2 using 3:2 with linespoints title 'gradient + erosion', "
       << "'' index 0 using 3:2:(sprintf('%d', $1)) with labels offset 1,1 notitle\n";
    WriteText(a.out + "/fig5.gp", gp.str());
    GEOSEM_CHECK(std::system(("gnuplot '" + a.out + "/fig5.gp'").c_str()) == 0, a.out, "/fig5.gp: gnuplot failed");
    md << "\n![Fig. 5](fig5.png)\n";
  } else {
    md << "\n(gnuplot not installed: no fig5.png; the curves are in fig5.dat / fig5.json)\n";
  }
  WriteText(a.out + "/fig5.md", md.str());
  return md.str();
}

// Timings: the real pipeline (stereo, network, filters, integration, meshing) at 3 / 5 / 10 cm
// and 5 / 10 m, on the first rig positions of the sequence.
std::string RunTimings(const ExperimentOptions& a, int timing_frames) {
  Experiment e(a);
  json rows = json::array();
  std::ostringstream md;
  md << "# Timings of the online pipeline (" << e.sequence().name() << ", " << timing_frames << " rig positions x "
     << a.pairs.size() << " pairs; medians in ms per stereo pair; this machine's cores: all)\n\n"
     << "| voxel | range | stereo | network | filters | integration | mesh update | frame (latency) | per pair "
        "(throughput) | final mesh |\n|---|---|---|---|---|---|---|---|---|---|\n";
  {
    // Warm-up, not timed: the first network passes of a process allocate (measured: the first
    // setting's median network time was 2.4x the others' without it).
    pipeline::MapperOptions o;
    o.model = a.net.model;
    o.device = a.net.device;
    pipeline::Mapper m(o);
    pipeline::SequenceSourceOptions so;
    so.last_frame = e.sequence().frames().front();
    pipeline::SequenceSource src(e.sequence(), so);
    m.ProcessStream([&](pipeline::FrameInput* in) { return src.Next(in); }, [](pipeline::FrameReport&) {});
  }
  for (double voxel : {0.03, 0.05, 0.10})
    for (double range : {5.0, 10.0}) {
      pipeline::MapperOptions o;
      o.model = a.net.model;
      o.device = a.net.device;
      o.map.voxel_size = voxel;
      o.integrate.max_range = range;
      o.filter = filter::DepthFilterOptions::Preset("gradient", a.gradient, a.erosion_radius);
      pipeline::Mapper m(o);
      pipeline::SequenceSourceOptions so;
      so.cams.clear();
      for (int p : a.pairs) so.cams.push_back(2 * p);
      so.last_frame = e.sequence().frames().front() + timing_frames - 1;
      pipeline::SequenceSource src(e.sequence(), so);
      std::map<std::string, std::vector<double>> t;
      Progress progress("experiment timings", src.size(), "pairs", !a.quiet);
      Stopwatch wall;
      m.ProcessStream([&](pipeline::FrameInput* in) { return src.Next(in); },
                      [&](pipeline::FrameReport& r) {
                        t["stereo_ms"].push_back(r.times.stereo_ms);
                        t["net_ms"].push_back(r.times.net_ms);
                        t["filter_ms"].push_back(r.times.filter_ms);
                        t["integrate_ms"].push_back(r.times.integrate_ms);
                        t["mesh_ms"].push_back(r.times.mesh_ms);
                        t["frame_ms"].push_back(r.times.frame_ms);
                        progress.Advance();
                      });
      progress.Finish();
      const double per_pair = wall.ElapsedMs() / src.size();
      m.Finish();
      json row = {{"voxel_m", voxel}, {"max_range_m", range}, {"pairs", src.size()}, {"per_pair_ms", per_pair},
                  {"final_mesh_ms", m.summary().final_mesh_ms}};
      for (const auto& [k, v] : t) row[k + "_median"] = Median(v);
      rows.push_back(row);
      md << "| " << Fmt(voxel * 100, "%.0f cm") << " | " << Fmt(range, "%.0f m") << " | "
         << Fmt(row["stereo_ms_median"], "%.0f") << " | " << Fmt(row["net_ms_median"], "%.0f") << " | "
         << Fmt(row["filter_ms_median"], "%.1f") << " | " << Fmt(row["integrate_ms_median"], "%.1f") << " | "
         << Fmt(row["mesh_ms_median"], "%.1f") << " | " << Fmt(row["frame_ms_median"], "%.0f") << " | "
         << Fmt(per_pair, "%.0f") << " | " << Fmt(m.summary().final_mesh_ms, "%.0f") << " |\n";
    }
  json out = {{"sequence", e.sequence_dir()}, {"frames", timing_frames}, {"rows", rows}};
  io::run_layout::WriteJson(a.out + "/timings.json", out);
  WriteText(a.out + "/timings.md", md.str());
  return md.str();
}

std::string RunSweep(const ExperimentOptions& a, const SweepOptions& sw) {
  Experiment e(a);
  std::vector<Setting> settings;
  for (double g : sw.gradients)
    for (int r : sw.radii)
      for (double mw : sw.min_weights)
        for (double rng : sw.ranges)
          for (int sup : sw.supports)
            for (double agree : sw.agrees) {
          Setting x;
          x.agree = agree;
          x.agree_source = sw.agree_source;
          x.support = sup;
          x.filter = r > 0 ? "erosion" : (g > 0 ? "gradient" : "none");
          x.gradient = g;
          x.erosion_radius = r;
          x.min_weight = mw;
          x.max_range = rng;
          x.name = "sweep_g" + Fmt(g, "%.3f") + "_r" + std::to_string(r) + "_w" + Fmt(mw, "%.0f") + "_" +
                   Fmt(rng, "%.0f") + "m" + (sup ? "_support" : "") +
                   (agree > 0 ? "_agree" + sw.agree_source + Fmt(agree, "%.3f") : "");
          settings.push_back(x);
        }
  const json rows = RunAll(e, settings, "sweep");
  std::ostringstream md;
  md << "# Filter / fusion sweep (" << e.sequence().name() << ", network depth and labels)\n\n"
     << "| gradient | erosion r | min weight | support | agreement | range | 3DRMS accuracy (m) | 3DRMS completeness | rec->GT % < 5 cm | "
        "GT->rec % < 5 cm | label agreement |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows)
    md << "| " << Fmt(r["setting"]["gradient"], "%.3f") << " | " << r["setting"]["erosion_radius"].get<int>() << " | "
       << Fmt(r["setting"]["min_weight"], "%.0f") << " | " << (r["setting"].value("stereo_support", false) ? "yes" : "no")
       << " | "
       << (r["setting"].value("stereo_agreement", 0.0) > 0
               ? r["setting"].value("agreement_source", std::string()) + " " +
                     Fmt(r["setting"]["stereo_agreement"], "%.2f")
               : std::string("no"))
       << " | " << Fmt(r["setting"]["range_m"][1], "%.0f") << " | "
       << Fmt(Get(r, {"rdms", "accuracy_m"})) << " | " << Fmt(100 * Get(r, {"rdms", "completeness"}), "%.1f %%")
       << " | " << Fmt(100 * Get(r, {"table4", "full", "rec_to_gt", "frac_below"}), "%.1f") << " | "
       << Fmt(100 * Get(r, {"table4", "full", "gt_to_rec", "frac_below"}), "%.1f") << " | "
       << Fmt(100 * Get(r, {"vertex_label_agreement"}), "%.1f %%") << " |\n";
  json out = {{"sequence", e.sequence_dir()}, {"frames", a.frames}, {"rows", rows}};
  io::run_layout::WriteJson(a.out + "/sweep.json", out);
  WriteText(a.out + "/sweep.md", md.str());
  return md.str();
}

std::string RunUncertainty(const ExperimentOptions& a, const UncertaintySweepOptions& sw) {
  Experiment e(a);
  std::vector<Setting> settings;
  for (const std::string& w : sw.weightings)
    for (double mw : sw.min_weights) {
      Setting x;
      x.weighting = w;
      x.sigma_ref = sw.sigma_ref;
      x.min_weight = mw;
      x.name = "unc_" + w + "_w" + Fmt(mw, "%.2f") + (w == "none" ? "" : "_s" + Fmt(sw.sigma_ref, "%.3f"));
      settings.push_back(x);
    }
  // The references of issue 20's curve: raw ELAS fused with GT labels, and GT depth (completeness scale).
  for (const char* d : {"elas", "gt"})
    for (double mw : sw.min_weights) {
      Setting x;
      x.depth = d;
      x.labels = "gt";
      x.filter = "none";
      x.min_weight = mw;
      x.name = std::string(d) + "_depth_gt_labels_w" + Fmt(mw, "%.2f");
      settings.push_back(x);
    }
  const json rows = RunAll(e, settings, "uncertainty");
  // "Of GT depth's": GT depth fused with today's evidence threshold (4 observations), the scale
  // of docs/pipeline.md's tables; the first GT row when 4 is not in the sweep.
  double gt_comp = NAN;
  for (const auto& r : rows)
    if (r["setting"]["depth"] == "gt" && (std::isnan(gt_comp) || Get(r, {"setting", "min_weight"}) == 4.0))
      gt_comp = Get(r, {"rdms", "completeness"});
  std::ostringstream md;
  md << "# Uncertainty-weighted fusion (" << e.sequence().name() << ", " << a.frames
     << " rig positions): 3DRMS accuracy against completeness over the evidence threshold\n\n"
     << "| depth | weighting | min weight | 3DRMS accuracy (m) | completeness | of GT depth's | mesh points < 5 cm | "
        "label agreement |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    const double comp = Get(r, {"rdms", "completeness"});
    md << "| " << r["setting"]["depth"].get<std::string>() << (r["setting"]["labels"] == "gt" ? " + GT labels" : "")
       << " | " << r["setting"].value("weighting", std::string("none")) << " | " << Fmt(r["setting"]["min_weight"], "%.2f")
       << " | " << Fmt(Get(r, {"rdms", "accuracy_m"}), "%.4f") << " | " << Fmt(100 * comp, "%.2f %%") << " | "
       << Fmt(100 * comp / gt_comp, "%.0f %%") << " | "
       << Fmt(100 * Get(r, {"table4", "full", "rec_to_gt", "frac_below"}), "%.1f %%") << " | "
       << Fmt(100 * Get(r, {"vertex_label_agreement"}), "%.1f %%") << " |\n";
  }
  json out = {{"sequence", e.sequence_dir()}, {"frames", a.frames}, {"gt_completeness", gt_comp},
              {"gt_completeness_note", "GT depth + GT labels at min weight 4 (today's default threshold)"}, {"rows", rows}};
  io::run_layout::WriteJson(a.out + "/uncertainty.json", out);
  WriteText(a.out + "/uncertainty.md", md.str());
  return md.str();
}

}  // namespace geosem::mapexp
