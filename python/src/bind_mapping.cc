// geosem.Mapper (the semantic map fed by its caller), geosem.Pipeline (geosem run's stages, one
// stereo pair at a time) and geosem.eval_mesh.
#include <pybind11/stl.h>

#include <memory>
#include <mutex>
#include <optional>
#include <type_traits>
#include <variant>

#include "bindings.h"
#include "convert.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/eval/mesh_eval.h"
#include "geosem/map/map_io.h"
#include "geosem/maptools/map_tools.h"
#include "geosem/pipeline/map_file.h"
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/perception.h"
#include "geosem/pipeline/run_options.h"
#include "geosem/pipeline/semantic_mapper.h"

namespace geosem::python {
namespace {

// Sets the declared setting `name` (core/options.h) from a Python value; false when `list` has
// no such setting.
bool SetOption(const OptionList& list, const std::string& name, py::handle value) {
  const OptionSpec* spec = list.Find(name);
  if (!spec) return false;
  std::visit([&](auto* field) { *field = value.cast<std::remove_pointer_t<decltype(field)>>(); }, spec->field);
  return true;
}

std::vector<uint8_t> ClassIdsFrom(py::object classes) {
  if (classes.is_none()) return TsdfMapOptions::DefaultClassIds();
  std::vector<uint8_t> ids;
  for (py::handle c : classes) {
    if (py::isinstance<py::str>(c)) {
      ids.push_back(ClassTable::IdFromName(c.cast<std::string>()));
    } else {
      const int id = c.cast<int>();
      if (id < 1 || id > 9) ValueError("classes", "class id " + std::to_string(id) + " is not a fused class (1..9)");
      ids.push_back(static_cast<uint8_t>(id));
    }
  }
  return ids;
}

py::dict MapInfo(const TsdfMap& map, const IntegratorOptions& io, double min_weight, size_t frames,
                 const std::string& previous_metadata) {
  const maptools::MapSummary s = maptools::SummarizeMap(map);
  py::dict d;
  d["voxel_size"] = map.voxel_size();
  py::dict classes;
  for (uint8_t id : map.class_ids()) classes[py::int_(id)] = ClassTable::Name(id);
  d["classes"] = classes;
  d["semantic_fusion"] = SemanticFusionName(map.semantic_fusion());
  d["truncation"] = io.TruncationFor(map.voxel_size());
  d["range"] = py::make_tuple(io.min_range, io.max_range);
  d["weighting"] = io.weighting == DepthWeighting::kConstant ? "constant" : "inverse-square";
  d["max_weight"] = io.max_weight;
  d["min_weight"] = min_weight;
  d["evidence_views"] = map.options().evidence_views;  // the evidence filter's view rule (0 = off)
  d["evidence_views_bonus"] = map.options().evidence_views_bonus;
  d["blocks"] = s.blocks;
  d["voxels_allocated"] = s.voxels_allocated;
  d["voxels_observed"] = s.voxels_observed;
  d["memory_bytes"] = s.memory_bytes;
  d["bytes_per_voxel"] = s.bytes_per_voxel;
  d["bounds"] = py::make_tuple(py::make_tuple(s.min.x(), s.min.y(), s.min.z()), py::make_tuple(s.max.x(), s.max.y(), s.max.z()));
  py::dict class_voxels;
  for (size_t c = 0; c < s.class_ids.size(); ++c) class_voxels[py::str(ClassTable::Name(s.class_ids[c]))] = s.class_voxels[c];
  d["class_voxels"] = class_voxels;
  d["voxel_data_crc32"] = s.voxel_data_crc32;
  d["frames"] = frames;
  py::object prov = py::list();
  if (!previous_metadata.empty()) {
    py::object meta = JsonToPython(previous_metadata);
    if (py::isinstance<py::dict>(meta) && meta.contains("provenance")) prov = meta["provenance"];
  }
  d["provenance"] = prov;
  return d;
}

// Calls on one Mapper / Pipeline from several Python threads are serialised by its mutex, taken
// only with the GIL released (so a thread waiting for it never blocks the interpreter).
py::tuple MeshOf(const TsdfMap& map, double min_weight, const MeshOptions& mesh_options, std::mutex* mu) {
  GEOSEM_CHECK(std::isfinite(min_weight) && min_weight >= 0, "min_weight must be >= 0, got ", min_weight);
  TriangleMesh mesh;
  {
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(*mu);
    mesh = maptools::MeshMap(map, min_weight, mesh_options);
  }
  return MeshTuple(std::move(mesh));
}

void SaveMapFile(const std::string& path, const TsdfMap& map, const pipeline::SemanticMapperOptions& o,
                 const std::string& what, size_t frames, const std::string& previous, std::mutex* mu) {
  const IntegratorOptions& io = o.integrate;
  pipeline::MapInput in;
  in.uncertainty = o.uncertainty_weighting;
  in.depth = in.labels = "python";
  in.command = "python: geosem." + what;
  in.version = kVersion;
  in.inputs = frames;
  py::gil_scoped_release nogil;
  std::lock_guard<std::mutex> lock(*mu);
  SaveMap(path, map, pipeline::MapMetadata(map, io, in, previous));
}

// geosem.Mapper.
class PyMapper {
 public:
  explicit PyMapper(const pipeline::SemanticMapperOptions& o) : mapper_(o) {}

  static std::unique_ptr<PyMapper> Create(std::pair<double, double> range, py::object classes, const std::string& weighting,
                                          bool bayes, bool incremental, const py::kwargs& kw) {
    pipeline::SemanticMapperOptions o = pipeline::FileFusionDefaults();
    const OptionList settings = pipeline::FusionOptions(&o);
    for (auto [key, value] : kw)
      if (!SetOption(settings, key.cast<std::string>(), value))
        throw py::type_error("Mapper() got an unexpected keyword argument '" + key.cast<std::string>() +
                             "' (help(geosem.Mapper) lists them)");
    o.map.class_ids = ClassIdsFrom(classes);
    o.map.semantic_fusion = bayes ? SemanticFusion::kBayesian : SemanticFusion::kAverage;
    pipeline::CheckRange(range.first, range.second);
    o.integrate.min_range = range.first;
    o.integrate.max_range = range.second;
    // Both parts: the range weighting and the network's uncertainty (integrate()'s depth_sigma /
    // class_confidence / raw_depth then feed it).
    pipeline::ParseWeighting(weighting, &o.integrate.weighting, &o.uncertainty_weighting.mode);
    o.incremental = incremental;
    o.Check();
    return std::make_unique<PyMapper>(o);
  }

  static std::unique_ptr<PyMapper> Load(const std::string& path, double min_weight, int threads) {
    std::string meta;
    TsdfMap map;
    {
      py::gil_scoped_release nogil;
      map = LoadMap(path, &meta);
    }
    pipeline::SemanticMapperOptions o;
    o.map.class_ids = map.class_ids();
    pipeline::ApplyMapSettings(map, meta, path, {}, &o);
    o.min_weight = min_weight;
    o.threads = threads;
    auto m = std::make_unique<PyMapper>(o);
    m->mapper_.StartFrom(std::move(map), path);
    m->previous_ = meta;
    return m;
  }

  py::dict Integrate(const ArrayArg& depth, const ArrayArg& K, const ArrayArg& cam_from_world, const ArrayArg& labels,
                     const ArrayArg& scores, const ArrayArg& depth_sigma, const ArrayArg& class_confidence,
                     const ArrayArg& raw_depth) {
    // geosem fuse's step for each depth map (FinishFrame with no filter: ids above 9 become
    // Background, the depth is fused as given), without copying arrays that view a Frame.
    DepthImage depth_storage;
    LabelImage label_storage;
    ClassScores score_storage;
    const DepthImage& d = DepthRef(depth, "depth", &depth_storage);
    const PinholeCamera camera = CameraFromK(K, d.width(), d.height());
    const Rigid3d pose = PoseFromArray(cam_from_world, "cam_from_world");
    const std::vector<uint8_t>& ids = mapper_.map().class_ids();
    auto size_check = [&](const char* name, int w, int h) {
      if (w != d.width() || h != d.height())
        ValueError(name, "is " + std::to_string(w) + "x" + std::to_string(h) + ", the depth map " +
                             std::to_string(d.width()) + "x" + std::to_string(d.height()));
    };
    const LabelImage* l = nullptr;
    const ClassScores* sc = nullptr;
    if (!labels.is_none()) {
      l = &LabelsRef(labels, "labels", &label_storage);
      size_check("labels", l->width(), l->height());
    }
    if (!scores.is_none()) {
      score_storage = ScoresFromArray(scores, "scores");
      size_check("scores", score_storage.width, score_storage.height);
      if (static_cast<size_t>(score_storage.num_classes) != ids.size())
        ValueError("scores", "has " + std::to_string(score_storage.num_classes) + " channels, the map fuses " +
                                 std::to_string(ids.size()) + " classes");
      sc = &score_storage;
    }
    if (ids.empty() && (l || sc)) ValueError(l ? "labels" : "scores", "given to a geometry-only map (classes=[])");
    // The uncertainty weighting's inputs (weighting="...,uncertainty" and the like): checked here
    // by the same function as geosem fuse's _dsigma.bin / _sconf.bin, so a missing, misshapen or
    // non-finite one is a ValueError naming it, never fused.
    const pipeline::UncertaintyWeightOptions& uw = mapper_.options().uncertainty_weighting;
    DepthImage sigma_storage, raw_storage, conf_storage;
    auto given_or_null = [&](const ArrayArg& a, const char* name, DepthImage* storage, bool needed) -> const DepthImage* {
      if (a.is_none()) return nullptr;
      if (!needed)
        ValueError(name, std::string("given, but this Mapper's weighting (") +
                             pipeline::UncertaintyWeightingName(uw.mode) +
                             ") does not use it: Mapper(weighting=\"constant,uncertainty\") and the like");
      const DepthImage& img = DepthRef(a, name, storage);
      size_check(name, img.width(), img.height());
      return &img;
    };
    const DepthImage* sg = given_or_null(depth_sigma, "depth_sigma", &sigma_storage, uw.NeedsDepthSigma());
    const DepthImage* cf = given_or_null(class_confidence, "class_confidence", &conf_storage, uw.NeedsConfidence());
    const DepthImage* rw = given_or_null(raw_depth, "raw_depth", &raw_storage, uw.NeedsStereo());
    ImageF wd, wc;
    if (uw.mode != pipeline::UncertaintyWeighting::kNone) {
      try {
        pipeline::UncertaintyWeights(uw, d.width(), d.height(), sg, cf, rw, "Mapper.integrate", &wd, &wc);
      } catch (const Error& e) {  // bad arguments, as the other arrays': ValueError
        throw py::value_error(e.what());
      }
    }
    pipeline::IntegrationReport r;
    {
      py::gil_scoped_release nogil;
      std::lock_guard<std::mutex> lock(mu_);
      r = mapper_.Integrate(d, camera, pose, l, sc, wd.empty() ? nullptr : &wd, wc.empty() ? nullptr : &wc);
    }
    ++frames_;
    py::dict out;
    out["pixels_used"] = r.integrate.pixels_used;
    out["blocks_touched"] = r.integrate.blocks_touched;
    out["integrate_ms"] = r.integrate_ms;
    out["mesh_ms"] = r.mesh_ms;
    return out;
  }

  py::tuple Mesh(std::optional<double> min_weight) {
    const double w = min_weight.value_or(mapper_.options().min_weight);
    return MeshOf(mapper_.map(), w, mapper_.options().mesh, &mu_);
  }
  void Save(const std::string& path) {
    SaveMapFile(path, mapper_.map(), mapper_.options(), "Mapper", frames_, previous_, &mu_);
  }
  py::dict Info() {
    std::lock_guard<std::mutex> lock(mu_);
    return MapInfo(mapper_.map(), mapper_.options().integrate, mapper_.options().min_weight, frames_, previous_);
  }

 private:
  pipeline::SemanticMapper mapper_;
  size_t frames_ = 0;
  std::string previous_;  // metadata of the map it continues
  std::mutex mu_;
};

// geosem.Pipeline.
class PyPipeline {
 public:
  explicit PyPipeline(const py::kwargs& kw) {
    pipeline::MapperOptions o;
    pipeline::RunChoices c;
    const OptionList choices = pipeline::RunChoiceOptions(&c), fusion = pipeline::FusionOptions(&o),
                     network = pipeline::NetworkOptions(&o);
    for (auto [key, value] : kw) {
      const std::string k = key.cast<std::string>();
      if (k == "min_weight") c.min_weight_given = true;  // else the uncertainty default's threshold (run_options.h)
      if (SetOption(choices, k, value) || SetOption(fusion, k, value) || SetOption(network, k, value)) continue;
      if (k == "gradient") { if (!value.is_none()) c.gradient = value.cast<double>(); }
      else if (k == "erosion_radius") { if (!value.is_none()) c.erosion_radius = value.cast<int>(); }
      else if (k == "range") std::tie(c.min_range, c.max_range) = value.cast<std::pair<double, double>>();
      else if (k == "net_work_size") {
        if (!value.is_none()) std::tie(o.net_work_width, o.net_work_height) = value.cast<std::pair<int, int>>();
      } else if (k == "incremental") o.incremental = value.cast<bool>();
      else if (k == "net_threads") o.net_threads = value.cast<int>();
      else if (k == "check_stereo") o.check_stereo = value.cast<std::string>();
      else throw py::type_error("Pipeline() got an unexpected keyword argument '" + k + "' (help(geosem.Pipeline) lists them)");
    }
    c.overlap = false;  // one pair per call
    pipeline::ApplyRunChoices(c, &o);
    py::gil_scoped_release nogil;
    mapper_ = std::make_unique<pipeline::Mapper>(o);
  }

  py::dict Process(const ArrayArg& left, const ArrayArg& right, const ArrayArg& K, double baseline_m, const ArrayArg& cam_from_world,
                   const ArrayArg& right_cam_from_world, const ArrayArg& gt_depth, const ArrayArg& gt_labels) {
    pipeline::FrameInput in;
    in.pair = PairFromArrays(left, right, K, baseline_m, cam_from_world, right_cam_from_world);
    in.pair.left.frame = in.pair.right.frame = static_cast<int>(frames_);
    in.where = "pair " + std::to_string(frames_);
    if (!gt_depth.is_none()) {
      in.pair.left.depth = DepthFromArray(gt_depth, "gt_depth");
      if (!in.pair.left.depth.SameSize(in.pair.left.rgb)) ValueError("gt_depth", "must have the left image's size");
    }
    if (!gt_labels.is_none()) {
      in.pair.left.labels = LabelsFromArray(gt_labels, "gt_labels");
      if (!in.pair.left.labels.SameSize(in.pair.left.rgb)) ValueError("gt_labels", "must have the left image's size");
    }
    pipeline::FrameReport r;
    {
      py::gil_scoped_release nogil;
      std::lock_guard<std::mutex> lock(mu_);
      r = mapper_->Process(std::move(in));
    }
    ++frames_;
    py::dict d;
    auto opt_depth = [](DepthImage&& img) -> py::object {
      if (img.empty()) return py::none();
      return DepthArray(std::move(img));
    };
    d["depth"] = opt_depth(std::move(r.depth));
    d["fused_depth"] = opt_depth(std::move(r.fused_depth));
    d["raw_depth"] = opt_depth(std::move(r.raw_depth));
    d["labels"] = r.labels.empty() ? py::object(py::none()) : py::object(LabelArray(std::move(r.labels)));
    py::dict t;
    t["stereo_ms"] = r.times.stereo_ms;
    t["net_ms"] = r.times.net_ms;
    t["filter_ms"] = r.times.filter_ms;
    t["integrate_ms"] = r.times.integrate_ms;
    t["mesh_ms"] = r.times.mesh_ms;
    t["frame_ms"] = r.times.frame_ms;
    d["times"] = t;
    d["pixels_fused"] = r.integrate.pixels_used;
    d["mesh_blocks"] = r.mesh_blocks;
    return d;
  }

  py::tuple Mesh(std::optional<double> min_weight) {
    const double w = min_weight.value_or(mapper_->options().min_weight);
    return MeshOf(mapper_->map(), w, mapper_->options().mesh, &mu_);
  }
  void Save(const std::string& path) {
    SaveMapFile(path, mapper_->map(), mapper_->options().mapping(), "Pipeline", frames_, "", &mu_);
  }
  py::dict Info() {
    std::lock_guard<std::mutex> lock(mu_);
    py::dict d = MapInfo(mapper_->map(), mapper_->options().integrate, mapper_->options().min_weight, frames_, "");
    d["options"] = mapper_->options().ToString();
    d["model"] = mapper_->model_path();
    return d;
  }

 private:
  std::unique_ptr<pipeline::Mapper> mapper_;
  size_t frames_ = 0;
  std::mutex mu_;
};

}  // namespace

void BindMapping(py::module_& m) {
  static const std::string mapper_doc = [] {
    pipeline::SemanticMapperOptions o = pipeline::FileFusionDefaults();
    return std::string(R"(The semantic map fed by its caller (geosem fuse's loop): depth maps with their camera,
pose and class labels or probabilities in, a semantic TSDF and its labelled mesh out.

Mapper(range=(0.5, 5.0), classes=None, weighting="constant", bayes=False, incremental=False, **settings)

range: depths fused (m); classes: the class ids or names fused (None: 1..9; []: geometry only);
weighting: "constant" or "inverse-square", optionally with the network's uncertainty after a comma
("constant,uncertainty", "inverse-square,uncertainty-depth", ...: geosem fuse --weighting; integrate()
then takes depth_sigma / class_confidence); bayes: Bayesian label fusion instead of averaging;
incremental: re-mesh after every frame. settings (geosem fuse's flags, with their defaults):
)") + pipeline::FusionOptions(&o).Describe();
  }();
  py::class_<PyMapper>(m, "Mapper", mapper_doc.c_str())
      .def(py::init(&PyMapper::Create),
           py::arg("range") = std::make_pair(IntegratorOptions().min_range, IntegratorOptions().max_range),
           py::arg("classes") = py::none(),
           py::arg("weighting") = "constant", py::arg("bayes") = false, py::arg("incremental") = false)
      .def("integrate", &PyMapper::Integrate, py::arg("depth"), py::arg("K"), py::arg("cam_from_world"),
           py::arg("labels") = py::none(), py::arg("scores") = py::none(), py::kw_only(),
           py::arg("depth_sigma") = py::none(), py::arg("class_confidence") = py::none(),
           py::arg("raw_depth") = py::none(),
           R"(Fuses one depth map: depth H x W float32 metres (0, NaN, inf = none; float64 is converted),
K 3 x 3, cam_from_world 4 x 4 (a rigid transform that maps world points into the camera),
and labels (H x W class ids; above 9 = Background) or scores (H x W x C probabilities, one
channel per fused class, in the order of info()["classes"]), or neither. Frames are fused in
call order; the GIL is released while it runs. Returns counts and times.
Uncertainty weighting (Mapper(weighting="constant,uncertainty"), docs/fusion.md): depth_sigma
(H x W, the network's expected |depth error| in metres, Predictor(uncertainty=True)) for the
depth part, class_confidence (H x W in [0, 1]) for the classes part, raw_depth (the stereo
depth) for "stereo-distance"; a part's input missing, misshapen or not finite is a ValueError.)")
      .def("mesh", &PyMapper::Mesh, py::arg("min_weight") = py::none(),
           R"(The labelled mesh after the evidence filter (min_weight; None: the mapper's), on a copy of
the map: (vertices N x 3 float32, faces M x 3 int32, labels N uint8), each owning its buffer.)")
      .def("save", &PyMapper::Save, py::arg("path"),
           "Saves the map as fused (before the evidence filter) with its settings and provenance, atomically "
           "(geosem map info / mesh / merge / query read it; geosem run --map-in continues it).")
      .def_static("load", &PyMapper::Load, py::arg("path"), py::arg("min_weight") = 2.0, py::arg("threads") = 0,
                  "A saved map (geosem run / fuse / Mapper.save) to continue: voxel size, classes, truncation, range "
                  "and weighting come from the file.")
      .def("info", &PyMapper::Info, "The map's size, settings, class voxels and provenance, as a dict.");

  static const std::string pipeline_doc = [] {
    pipeline::MapperOptions o;
    pipeline::RunChoices c;
    return std::string(R"(geosem run's stages on one stereo pair at a time: stereo -> network -> filters -> fusion.

Pipeline(**options) takes geosem run's options by their flag names with _ for -: gradient,
erosion_radius (the filter preset's thresholds; None: the preset's), range=(min, max),
net_work_size=(w, h), check_stereo, net_threads, incremental, and (with their defaults):
)") + pipeline::RunChoiceOptions(&c).Describe() + pipeline::FusionOptions(&o).Describe() +
           pipeline::NetworkOptions(&o).Describe();
  }();
  py::class_<PyPipeline>(m, "Pipeline", pipeline_doc.c_str())
      .def(py::init<const py::kwargs&>())
      .def("process", &PyPipeline::Process, py::arg("left"), py::arg("right"), py::arg("K"), py::arg("baseline_m"),
           py::arg("cam_from_world"), py::kw_only(), py::arg("right_cam_from_world") = py::none(),
           py::arg("gt_depth") = py::none(), py::arg("gt_labels") = py::none(),
           R"(Processes one rectified stereo pair (H x W x 3 uint8 each) seen by the left camera K at
cam_from_world (4 x 4); the right camera is baseline_m along the left camera's x axis, or at
right_cam_from_world (4 x 4, world to right camera) when given. gt_depth / gt_labels are
needed for depth="gt" / labels="gt". Returns depth (the network's or stereo's), fused_depth
(after the filters), raw_depth (stereo), labels and per-stage times. The GIL is released while
it runs; Ctrl-C raises KeyboardInterrupt when the pair is done.)")
      .def("mesh", &PyPipeline::Mesh, py::arg("min_weight") = py::none(),
           "The labelled mesh after the evidence filter: (vertices, faces, labels), as Mapper.mesh.")
      .def("save", &PyPipeline::Save, py::arg("path"), "Saves the map as fused, as Mapper.save.")
      .def("info", &PyPipeline::Info, "The map's size and settings, and the pipeline's options, as a dict.");

  m.def(
      "eval_mesh",
      [](const ArrayArg& vertices, const ArrayArg& faces, const ArrayArg& labels, const ArrayArg& gt_points, const ArrayArg& gt_labels,
         bool drop_background, bool protocol, int threads) {
        TriangleMesh mesh;
        mesh.vertices = PointsFromArray(vertices, "vertices");
        mesh.faces = FacesFromArray(faces, "faces", mesh.vertices.size());
        if (!labels.is_none()) mesh.vertex_labels = IdsFromArray(labels, "labels", mesh.vertices.size());
        PointCloud gt;
        gt.points = PointsFromArray(gt_points, "gt_points");
        if (!gt_labels.is_none()) gt.labels = IdsFromArray(gt_labels, "gt_labels", gt.points.size());
        eval::EvalMeshOptions o;
        o.drop_background = drop_background;
        o.run_protocol = protocol;
        o.threads = threads;
        o.labels_from_colors = false;
        std::string text;
        {
          py::gil_scoped_release nogil;
          const eval::MeshEvalReport r = eval::EvaluateMesh(gt, mesh, o);
          text = eval::ReportToJson(r).dump();
        }
        return JsonToPython(text);
      },
      py::arg("vertices"), py::arg("faces"), py::arg("labels"), py::arg("gt_points"), py::arg("gt_labels"),
      py::kw_only(), py::arg("drop_background") = false, py::arg("protocol") = true, py::arg("threads") = 0,
      R"(Evaluates a labelled mesh against a GT point cloud, as geosem eval mesh does: a dict with
Table 4 (accuracy and completeness at the paper's thresholds), Table 5 (semantic accuracy of
the labels transferred to the GT points, when both have labels) and the 3DRMS protocol
(accuracy and completeness; protocol=False skips it).)");
}

}  // namespace geosem::python
