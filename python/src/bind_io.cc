// geosem.Error, the class table, files (PLY, 3DRMS depth maps) and 3DRMS-layout sequences.
#include <pybind11/stl.h>

#include <algorithm>
#include <cstring>

#include "bindings.h"
#include "convert.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"

namespace geosem::python {
namespace {

py::object OptionalView(const py::object& self, const Frame& f, bool depth) {
  if (depth) {
    if (f.view.depth.empty()) return py::none();
    return ViewArray<float>(f.view.depth.data(), {f.view.depth.height(), f.view.depth.width()}, self);
  }
  if (f.view.labels.empty()) return py::none();
  return ViewArray<uint8_t>(f.view.labels.data(), {f.view.labels.height(), f.view.labels.width()}, self);
}

py::dict PlyDict(TriangleMesh&& m) {
  py::dict d;
  const py::ssize_t nv = static_cast<py::ssize_t>(m.vertices.size()), nf = static_cast<py::ssize_t>(m.faces.size());
  auto colors = [](std::vector<Rgb8>&& c, py::ssize_t n) -> py::object {
    if (c.empty()) return py::none();
    return OwningArray<uint8_t>(std::move(c), {n, 3});
  };
  auto labels = [](std::vector<uint8_t>&& l, py::ssize_t n) -> py::object {
    if (l.empty()) return py::none();
    return OwningArray<uint8_t>(std::move(l), {n});
  };
  d["vertex_colors"] = colors(std::move(m.vertex_colors), nv);
  d["vertex_labels"] = labels(std::move(m.vertex_labels), nv);
  d["face_colors"] = colors(std::move(m.face_colors), nf);
  d["face_labels"] = labels(std::move(m.face_labels), nf);
  d["vertices"] = OwningArray<float>(std::move(m.vertices), {nv, 3});
  d["faces"] = OwningArray<int32_t>(std::move(m.faces), {nf, 3});
  return d;
}

std::vector<Rgb8> ColorsFromArray(py::handle obj, const char* name, size_t n) {
  py::array a = py::array::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(0) != static_cast<py::ssize_t>(n) || a.shape(1) != 3 || a.dtype().kind() != 'u' ||
      a.itemsize() != 1)
    ValueError(name, "expected " + std::to_string(n) + " x 3 uint8 colours");
  const auto c = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
  std::vector<Rgb8> v(n);
  if (n) std::memcpy(reinterpret_cast<uint8_t*>(v.data()), c.data(), 3 * n);
  return v;
}

}  // namespace

void BindIo(py::module_& m) {
  m.def(
      "class_names", [] {
        py::dict d;
        for (const auto& c : ClassTable::All()) d[py::int_(c.id)] = c.name;
        return d;
      },
      "The class table: {id: name} for ids 0..9 (0 Unknown is ignored; 10 and 11 are read as 9 Background).");
  m.def(
      "class_colors", [] {
        py::dict d;
        for (const auto& c : ClassTable::All()) d[py::int_(c.id)] = py::make_tuple(c.color.r, c.color.g, c.color.b);
        return d;
      },
      "The class colours of meshes and label PNGs: {id: (r, g, b)} with 0..255 channels.");

  m.def(
      "read_ply",
      [](const std::string& path) {
        TriangleMesh mesh;
        {
          py::gil_scoped_release nogil;
          mesh = io::ReadPlyMesh(path);
        }
        return PlyDict(std::move(mesh));
      },
      py::arg("path"),
      R"(Reads a PLY mesh or point cloud (ASCII or binary, any property type).

Returns a dict: vertices (N x 3 float32), faces (M x 3 int32; M = 0 for a point cloud),
vertex_labels / face_labels (uint8 or None; from `label`, `class` or `scalar_s`),
vertex_colors / face_colors (N x 3 uint8 or None). Raises geosem.Error naming the file when
it is missing, truncated or malformed.)");

  m.def(
      "write_ply",
      [](const std::string& path, const ArrayArg& vertices, const ArrayArg& faces, const ArrayArg& labels, const ArrayArg& colors, bool ascii) {
        TriangleMesh mesh;
        mesh.vertices = PointsFromArray(vertices, "vertices");
        if (!faces.is_none()) mesh.faces = FacesFromArray(faces, "faces", mesh.vertices.size());
        if (!labels.is_none()) mesh.vertex_labels = IdsFromArray(labels, "labels", mesh.vertices.size());
        if (!colors.is_none()) mesh.vertex_colors = ColorsFromArray(colors, "colors", mesh.vertices.size());
        else if (!mesh.vertex_labels.empty())
          for (uint8_t id : mesh.vertex_labels) mesh.vertex_colors.push_back(ClassTable::Color(id));
        io::PlyWriteOptions o;
        if (ascii) o.format = io::PlyFormat::kAscii;
        py::gil_scoped_release nogil;
        io::WritePlyMesh(path, mesh, o);
      },
      py::arg("path"), py::arg("vertices"), py::arg("faces") = py::none(), py::arg("labels") = py::none(),
      py::arg("colors") = py::none(), py::arg("ascii") = false,
      R"(Writes a PLY mesh (or a point cloud when faces is None), atomically: on any error nothing
is left at `path`. labels (N class ids) become the vertex property `label` and, unless colors
(N x 3 uint8) are given, the class colours.)");

  m.def(
      "read_dmap",
      [](const std::string& path, int width, int height, bool ground_truth) {
        DepthImage d;
        {
          py::gil_scoped_release nogil;
          d = io::ReadDmap(path, width, height, ground_truth ? io::DepthRole::kGroundTruth : io::DepthRole::kPrediction);
        }
        return DepthArray(std::move(d));
      },
      py::arg("path"), py::arg("width"), py::arg("height"), py::arg("ground_truth") = false,
      R"(Reads a 3DRMS depth map (_dmap.bin: width x height little-endian float32, metres, 0 = none).

The file has no header, so the size must be given (the view's _undist.png has it). Returns
H x W float32. ground_truth=True applies the GT policy (every value finite and >= 0); else the
prediction policy (NaN and inf read as no depth). Raises geosem.Error naming the file for a
missing file, a wrong size or values the policy refuses.)");

  m.def(
      "write_dmap",
      [](const std::string& path, const ArrayArg& depth) {
        const DepthImage d = DepthFromArray(depth, "depth");
        py::gil_scoped_release nogil;
        io::WriteDmap(path, d);
      },
      py::arg("path"), py::arg("depth"), "Writes H x W depth (metres) as a 3DRMS _dmap.bin, atomically.");

  py::class_<Frame, std::shared_ptr<Frame>>(m, "Frame", R"(One camera view of a rig position (Sequence.frame).

rgb (H x W x 3 uint8), depth (H x W float32 metres, 0 invalid; None without a _dmap.bin),
labels (H x W uint8 class ids; None without a _gtr.png) are views of the frame's own images
(no copy; they keep the frame alive). K (3 x 3) and cam_from_world (4 x 4, maps world points
into the camera) are float64 arrays.)")
      .def_property_readonly("rgb",
                             [](py::object self) -> py::object {
                               const Frame& f = self.cast<const Frame&>();
                               if (f.view.rgb.empty()) return py::none();
                               return ViewArray<uint8_t>(reinterpret_cast<const uint8_t*>(f.view.rgb.data()),
                                                         {f.view.rgb.height(), f.view.rgb.width(), 3}, self);
                             })
      .def_property_readonly("depth", [](py::object self) { return OptionalView(self, self.cast<const Frame&>(), true); })
      .def_property_readonly("labels", [](py::object self) { return OptionalView(self, self.cast<const Frame&>(), false); })
      .def_property_readonly("K", [](const Frame& f) { return KArray(f.view.camera); })
      .def_property_readonly("cam_from_world", [](const Frame& f) { return PoseArray(f.view.cam_from_world); })
      .def_property_readonly("name", [](const Frame& f) { return f.name; })
      .def_property_readonly("cam", [](const Frame& f) { return f.view.cam; })
      .def_property_readonly("number", [](const Frame& f) { return f.view.frame; }, "The frame number in the file names.")
      .def_property_readonly("width", [](const Frame& f) { return f.view.camera.width; })
      .def_property_readonly("height", [](const Frame& f) { return f.view.camera.height; })
      .def("__repr__", [](const Frame& f) {
        return "<geosem.Frame " + f.name + " " + std::to_string(f.view.camera.width) + "x" +
               std::to_string(f.view.camera.height) + ">";
      });

  py::class_<io::Sequence>(m, "Sequence", R"(A 3DRMS-layout sequence folder (<env>_<scene>/vcam_<k>/...).

len(seq) is the number of rig positions (distinct frame numbers); seq.cameras the camera
numbers; seq.frame(cam, index) loads one view, index 0-based over the rig positions in frame
order. Raises geosem.Error naming the folder when it does not exist or has no vcam_<k> folder.)")
      .def(py::init([](const std::string& path) { return io::Sequence::Open(path); }), py::arg("path"))
      .def("__len__", [](const io::Sequence& s) { return s.frames().size(); })
      .def_property_readonly("cameras", &io::Sequence::cameras)
      .def_property_readonly("frame_numbers", [](const io::Sequence& s) { return s.frames(); },
                             "The frame numbers of the rig positions, in order.")
      .def_property_readonly("name", &io::Sequence::name)
      .def_property_readonly("path", &io::Sequence::dir)
      .def_property_readonly("scene", &io::Sequence::scene)
      .def_property_readonly("gt_cloud", [](const io::Sequence& s) -> py::object {
        if (s.scene().empty()) return py::none();
        const std::string p = io::GtModelPath(s.root(), s.scene());
        return FileExists(p) ? py::object(py::str(p)) : py::none();
      }, "The GT point cloud beside the sequence (model_10mm_<scene>.ply), or None.")
      .def(
          "frame",
          [](const io::Sequence& s, int cam, py::ssize_t index, bool rgb, bool depth, bool labels) {
            const std::vector<int> frames = s.frames();
            const py::ssize_t n = static_cast<py::ssize_t>(frames.size());
            if (index < 0) index += n;
            if (index < 0 || index >= n)
              throw py::index_error("frame index " + std::to_string(index) + " out of range: " + s.name() + " has " +
                                    std::to_string(n) + " rig positions");
            const std::vector<int> cams = s.cameras();
            if (std::find(cams.begin(), cams.end(), cam) == cams.end())
              throw py::index_error("camera " + std::to_string(cam) + " is not in " + s.name());
            auto f = std::make_shared<Frame>();
            {
              py::gil_scoped_release nogil;
              io::ViewParts parts;
              parts.rgb = rgb;
              parts.depth = depth;
              parts.labels = labels;
              f->view = s.LoadView(cam, frames[static_cast<size_t>(index)], parts);
            }
            f->name = s.name() + "/" + io::FrameStem(cam, f->view.frame);
            return f;
          },
          py::arg("cam"), py::arg("index"), py::kw_only(), py::arg("rgb") = true, py::arg("depth") = true,
          py::arg("labels") = true,
          "Loads camera `cam` at rig position `index` (0-based; negative from the end). rgb / depth / labels = "
          "False skip reading that part (it is then None); the camera and pose are always read.")
      .def("__repr__", [](const io::Sequence& s) {
        return "<geosem.Sequence " + s.dir() + ": " + std::to_string(s.frames().size()) + " rig positions, " +
               std::to_string(s.cameras().size()) + " cameras>";
      });
}

}  // namespace geosem::python
