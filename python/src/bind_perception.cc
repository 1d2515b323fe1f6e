// geosem.stereo and geosem.Predictor: the perception steps one at a time.
#include <pybind11/stl.h>

#include <map>
#include <mutex>
#include <string>

#include "bindings.h"
#include "convert.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/stereo/raw_depth.h"
#ifdef GEOSEM_HAVE_TORCH
#include "geosem/net/model_file.h"
#include "geosem/net/predictor.h"
#endif

namespace geosem::python {
namespace {

// A rectified pair: left camera K at `cam_from_world` (identity when None), the right one
// `baseline_m` to its right (x), or at `right_cam_from_world` when given.
StereoFrame MakePair(py::handle left, py::handle right, py::handle K, double baseline_m, py::handle cam_from_world,
                     py::handle right_cam_from_world) {
  StereoFrame f;
  f.left.rgb = RgbFromArray(left, "left");
  f.right.rgb = RgbFromArray(right, "right");
  if (!f.left.rgb.SameSize(f.right.rgb))
    ValueError("right", "is " + std::to_string(f.right.rgb.width()) + "x" + std::to_string(f.right.rgb.height()) +
                            ", the left image " + std::to_string(f.left.rgb.width()) + "x" +
                            std::to_string(f.left.rgb.height()));
  f.left.camera = CameraFromK(K, f.left.rgb.width(), f.left.rgb.height());
  f.right.camera = f.left.camera;
  f.left.cam_from_world = cam_from_world.is_none() ? Rigid3d() : PoseFromArray(cam_from_world, "cam_from_world");
  if (!right_cam_from_world.is_none()) {
    f.right.cam_from_world = PoseFromArray(right_cam_from_world, "right_cam_from_world");
  } else {
    if (!(std::isfinite(baseline_m) && baseline_m > 0)) ValueError("baseline_m", "must be > 0 metres, got " + std::to_string(baseline_m));
    // x_right = x_left - b: the right camera's centre is b along the left camera's x axis.
    f.right.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-baseline_m, 0, 0)) * f.left.cam_from_world;
  }
  f.left.cam = 0;
  f.right.cam = 1;
  return f;
}

// The SGBM variant and input of geosem.stereo's defaults: the shipped default model's (the one
// Predictor() loads), so that geosem.stereo with no arguments gives the raw depth it expects.
// The model file is read once per path (DefaultModelPath follows $GEOSEM_MODEL), not per call.
void DefaultModelsVariant(stereo::RawDepthOptions* o) {
#ifdef GEOSEM_HAVE_TORCH
  static std::mutex mu;
  static std::map<std::string, std::string> config_of;  // model path -> its stereo_config
  std::string config;  // none found (a library built without the models folder): sgbm, colour
  try {
    const std::string path = net::DefaultModelPath();
    std::lock_guard<std::mutex> lock(mu);
    auto it = config_of.find(path);
    if (it == config_of.end()) it = config_of.emplace(path, net::ReadModelFileInfo(path).config.stereo_config).first;
    config = it->second;
  } catch (const Error&) {
  }
  stereo::ReadSgbmVariant(config, o);
#else
  (void)o;
#endif
}

}  // namespace

namespace {
// predict's and network_inputs' raw_depth argument: None (no raw depth) or H x W of the image's size.
DepthImage RawDepthFor(const ImageRgb& img, const ArrayArg& raw_depth) {
  DepthImage raw;
  if (raw_depth.is_none()) return raw;
  raw = DepthFromArray(raw_depth, "raw_depth");
  if (!raw.SameSize(img))
    ValueError("raw_depth", "is " + std::to_string(raw.width()) + "x" + std::to_string(raw.height()) + ", rgb " +
                                std::to_string(img.width()) + "x" + std::to_string(img.height()));
  return raw;
}
}  // namespace

StereoFrame PairFromArrays(py::handle left, py::handle right, py::handle K, double baseline_m, py::handle cam_from_world,
                           py::handle right_cam_from_world) {
  return MakePair(left, right, K, baseline_m, cam_from_world, right_cam_from_world);
}

void BindPerception(py::module_& m) {
  m.def(
      "stereo",
      [](const ArrayArg& left, const ArrayArg& right, const ArrayArg& K, double baseline_m, const std::string& method,
         int num_disparities, double min_depth, double max_depth, const ArrayArg& right_cam_from_world,
         const py::object& sgbm_mode, const py::object& gray, const py::object& pad_left) {
        GEOSEM_CHECK(method == "sgbm" || method == "elas", "method must be sgbm or elas, got '", method, "'");
        const StereoFrame pair = MakePair(left, right, K, baseline_m, py::none(), right_cam_from_world);
        stereo::RawDepthOptions o;
        o.method = method;
        o.num_disparities = num_disparities;
        o.min_depth_m = min_depth;
        o.max_depth_m = max_depth;
        if (method == "sgbm") DefaultModelsVariant(&o);  // the defaults; the arguments below override
        if (!sgbm_mode.is_none()) o.sgbm_mode = sgbm_mode.cast<std::string>();
        if (!gray.is_none()) o.gray = gray.cast<bool>();
        if (!pad_left.is_none()) o.pad_left = pad_left.cast<bool>();
        o.Check();
        DepthImage d;
        {
          py::gil_scoped_release nogil;
          d = stereo::ComputeRawDepth(pair, o, "stereo");
        }
        return DepthArray(std::move(d));
      },
      py::arg("left"), py::arg("right"), py::arg("K"), py::arg("baseline_m"), py::arg("method") = "sgbm",
      py::arg("num_disparities") = 64, py::arg("min_depth") = 0.3, py::arg("max_depth") = 40.0,
      py::arg("right_cam_from_world") = py::none(), py::arg("sgbm_mode") = py::none(), py::arg("gray") = py::none(),
      py::arg("pad_left") = py::none(),
      R"(Stereo depth of a pair: H x W float32 z-depth in metres in the left image (0 = none).

left, right: H x W x 3 uint8; K: the left camera's 3 x 3 intrinsics (the right one has the
same); baseline_m: the right camera's distance along the left camera's x axis. A pair that
is not rectified is rectified first when right_cam_from_world (4 x 4, relative to the left
camera at the identity) is given instead. method: "sgbm" (OpenCV semi-global matching) or
"elas" (geosem's ELAS). sgbm_mode ("sgbm", "hh", "3way", "hh4") and gray: SGBM's variant and
whether it matches gray images; pad_left: SGBM also matches the left border, which it otherwise
leaves without depth (docs/stereo.md). The defaults (None) are the settings the shipped network was
trained on; Predictor.stereo_settings gives another model's (geosem.stereo(...,
**net.stereo_settings)). The GIL is released while it runs.)");

#ifdef GEOSEM_HAVE_TORCH
  py::class_<net::DepthSemanticsPredictor, std::shared_ptr<net::DepthSemanticsPredictor>>(
      m, "Predictor", R"(The multi-task network: RGB + raw stereo depth -> refined depth + class probabilities.

Predictor(model=None, device="cpu", threads=0, flip_average=False, work_size=None, uncertainty=False,
channels_last=True, int8=False): model is a
geosem model file (None: the shipped models/multitask_3way_unc.pt, or $GEOSEM_MODEL); device "cpu"
or "cuda" (a CUDA LibTorch build); threads LibTorch's intra-op threads (0 = all cores);
work_size (width, height) the working resolution (None: the model's); uncertainty: predict also
returns the expected |depth error| and the class confidence (a model with the uncertainty head,
e.g. the shipped one; docs/net.md); channels_last: run the convolutions on NHWC tensors on the CPU
(the same outputs to float rounding, faster; False: NCHW, docs/net.md "Speed"); int8: run the model's
int8 version, MODEL.int8.pt beside it (CPU; scripts/quantize_model.py makes it; docs/net.md).)")
      .def(py::init([](py::object model, const std::string& device, int threads, bool flip_average, py::object work_size,
                       bool uncertainty, bool channels_last, bool int8) {
             net::PredictorOptions o;
             o.channels_last = channels_last;
             o.int8 = int8;
             o.device = device;
             o.threads = threads;
             o.scores = true;
             o.flip_average = flip_average;
             o.uncertainty = uncertainty;
             if (!work_size.is_none()) {
               const auto wh = work_size.cast<std::pair<int, int>>();
               o.work_width = wh.first;
               o.work_height = wh.second;
             }
             o.Check();
             const std::string path = model.is_none() ? net::DefaultModelPath() : model.cast<std::string>();
             py::gil_scoped_release nogil;
             return std::make_shared<net::DepthSemanticsPredictor>(net::DepthSemanticsPredictor::Load(path, o));
           }),
           py::arg("model") = py::none(), py::arg("device") = "cpu", py::arg("threads") = 0,
           py::arg("flip_average") = false, py::arg("work_size") = py::none(), py::arg("uncertainty") = false,
           py::arg("channels_last") = true, py::arg("int8") = false)
      .def(
          "network_inputs",
          [](const net::DepthSemanticsPredictor& p, const ArrayArg& rgb, const ArrayArg& raw_depth) {
            const ImageRgb img = RgbFromArray(rgb, "rgb");
            const DepthImage raw = RawDepthFor(img, raw_depth);
            net::NetworkInputs in;
            {
              py::gil_scoped_release nogil;
              in = p.EncodeInputs(img, raw);
            }
            auto planes = [&](const std::vector<float>& v, py::ssize_t c) -> py::object {
              if (v.empty()) return py::none();
              py::array_t<float> a({c, py::ssize_t(in.height), py::ssize_t(in.width)});
              std::copy(v.begin(), v.end(), a.mutable_data());
              return std::move(a);
            };
            return py::make_tuple(planes(in.rgb, 3), planes(in.depth, 2));
          },
          py::arg("rgb"), py::arg("raw_depth") = py::none(),
          R"(The network's inputs for this image and raw depth, as predict builds them: (rgb, depth),
3 x h x w and 2 x h x w float32 at the working size (ImageNet-normalised RGB; the encoded raw
depth and its validity mask; depth None for a model without a depth input). For running the same
network elsewhere (scripts/quantize_model.py calibrates on them).)")
      .def_property_readonly("int8", &net::DepthSemanticsPredictor::int8)
      .def(
          "predict",
          [](const net::DepthSemanticsPredictor& p, const ArrayArg& rgb, const ArrayArg& raw_depth) {
            const ImageRgb img = RgbFromArray(rgb, "rgb");
            const DepthImage raw = RawDepthFor(img, raw_depth);
            net::Prediction r;
            {
              py::gil_scoped_release nogil;
              r = p.Predict(img, raw);
            }
            if (!r.depth_sigma.empty())
              return py::make_tuple(DepthArray(std::move(r.depth)), ScoresArray(std::move(r.scores)),
                                    DepthArray(std::move(r.depth_sigma)), DepthArray(std::move(r.class_confidence)));
            return py::make_tuple(DepthArray(std::move(r.depth)), ScoresArray(std::move(r.scores)));
          },
          py::arg("rgb"), py::arg("raw_depth") = py::none(),
          R"(Returns (depth, class_probabilities): H x W float32 refined z-depth in metres (dense) and
H x W x C float32 softmax probabilities, channel c = class id c + 1 (see .class_ids). raw_depth
is the stereo depth the model was trained on (geosem.stereo with the defaults; NaN, inf and
<= 0 count as none). The GIL is released while it runs. With uncertainty=True: (depth,
class_probabilities, depth_sigma, class_confidence), the expected |depth error| in metres and
the largest class probability, both H x W float32.)")
      .def_property_readonly("classes",
                             [](const net::DepthSemanticsPredictor& p) {
                               std::vector<std::string> names;
                               for (int c = 0; c < p.config().num_classes; ++c) names.push_back(ClassTable::Name(uint8_t(c + 1)));
                               return names;
                             })
      .def_property_readonly("class_ids",
                             [](const net::DepthSemanticsPredictor& p) {
                               std::vector<int> ids;
                               for (int c = 0; c < p.config().num_classes; ++c) ids.push_back(c + 1);
                               return ids;
                             })
      .def_property_readonly("stereo_settings",
                             [](const net::DepthSemanticsPredictor& p) {
                               // The SGBM variant this model was trained on, as geosem.stereo's arguments.
                               stereo::RawDepthOptions o;
                               stereo::ReadSgbmVariant(p.config().stereo_config, &o);
                               py::dict d;
                               d["sgbm_mode"] = o.sgbm_mode;
                               d["gray"] = o.gray;
                               d["pad_left"] = o.pad_left;
                               return d;
                             })
      .def_property_readonly("num_parameters", &net::DepthSemanticsPredictor::num_parameters)
      .def_property_readonly("config", [](const net::DepthSemanticsPredictor& p) { return JsonToPython(p.config().ToJson()); });
#endif
}

}  // namespace geosem::python
