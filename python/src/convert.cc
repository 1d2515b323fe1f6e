#include "convert.h"

#include <cmath>

#include <algorithm>

#include "bindings.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem::python {

void ValueError(const std::string& name, const std::string& what) {
  throw py::value_error(name + ": " + what);
}

std::string DtypeName(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

namespace {

py::array AsArray(py::handle obj, const char* name) {
  if (obj.is_none()) ValueError(name, "expected an array, got None");
  py::array a = py::array::ensure(obj);
  if (!a) ValueError(name, std::string("expected a NumPy array, got ") + py::str(py::type::of(obj)).cast<std::string>());
  return a;
}

std::string ShapeString(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

template <typename T>
py::array_t<T, py::array::c_style> Contiguous(const py::array& a) {
  return py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
}

bool IsFloat(const py::array& a) { return a.dtype().kind() == 'f'; }
bool IsInteger(const py::array& a) { return a.dtype().kind() == 'i' || a.dtype().kind() == 'u'; }

}  // namespace

DepthImage DepthFromArray(py::handle obj, const char* name) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 2) ValueError(name, "expected an H x W depth map, got shape " + ShapeString(a));
  if (!IsFloat(a))
    ValueError(name, "expected float32 depth in metres, got " + DtypeName(a) +
                         (IsInteger(a) ? " (integer depth, e.g. millimetres: convert to metres first)" : ""));
  const auto c = Contiguous<float>(a);
  DepthImage d(static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)));
  if (d.size()) std::memcpy(d.data(), c.data(), d.size() * sizeof(float));
  return d;
}

ImageRgb RgbFromArray(py::handle obj, const char* name) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 3 || a.shape(2) != 3) ValueError(name, "expected an H x W x 3 RGB image, got shape " + ShapeString(a));
  if (a.dtype().kind() != 'u' || a.itemsize() != 1) ValueError(name, "expected uint8 RGB, got " + DtypeName(a));
  const auto c = Contiguous<uint8_t>(a);
  ImageRgb img(static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)));
  if (img.size()) std::memcpy(reinterpret_cast<uint8_t*>(img.data()), c.data(), img.size() * 3);
  return img;
}

LabelImage LabelsFromArray(py::handle obj, const char* name) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 2) ValueError(name, "expected H x W class ids, got shape " + ShapeString(a));
  if (!IsInteger(a)) ValueError(name, "expected integer class ids (uint8), got " + DtypeName(a));
  LabelImage l(static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)));
  if (a.dtype().kind() == 'u' && a.itemsize() == 1) {
    const auto c = Contiguous<uint8_t>(a);
    if (l.size()) std::memcpy(l.data(), c.data(), l.size());
  } else {
    const auto c = Contiguous<int64_t>(a);
    for (size_t i = 0; i < l.size(); ++i) {
      const int64_t v = c.data()[i];
      if (v < 0 || v > 255) ValueError(name, "class id " + std::to_string(v) + " at pixel " + std::to_string(i) + " is outside 0..255");
      l.data()[i] = static_cast<uint8_t>(v);
    }
  }
  uint8_t most = 0;
  for (uint8_t v : l.vec()) most = std::max(most, v);  // vectorised; the pixel is found only on failure
  if (most > 11)
    for (size_t i = 0; i < l.size(); ++i)
      if (l.data()[i] > 11)
        ValueError(name, "class id " + std::to_string(l.data()[i]) + " at pixel (" + std::to_string(i % l.width()) + ", " +
                             std::to_string(i / l.width()) + ") is above 11 (3DRMS ids are 0..11)");
  return l;
}

ClassScores ScoresFromArray(py::handle obj, const char* name) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 3) ValueError(name, "expected H x W x C class probabilities, got shape " + ShapeString(a));
  if (!IsFloat(a)) ValueError(name, "expected float32 probabilities, got " + DtypeName(a));
  if (a.shape(2) < 1) ValueError(name, "has no class channel");
  const auto c = Contiguous<float>(a);
  ClassScores s(static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)), static_cast<int>(a.shape(2)));
  if (!s.data.empty()) std::memcpy(s.data.data(), c.data(), s.data.size() * sizeof(float));
  for (float v : s.data)
    if (!(v >= 0) || !std::isfinite(v)) ValueError(name, "holds " + std::to_string(v) + ": probabilities must be finite and >= 0");
  return s;
}

std::vector<Eigen::Vector3f> PointsFromArray(py::handle obj, const char* name) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 2 || a.shape(1) != 3) ValueError(name, "expected N x 3 points, got shape " + ShapeString(a));
  if (!IsFloat(a)) ValueError(name, "expected float32 coordinates, got " + DtypeName(a));
  const auto c = Contiguous<float>(a);
  std::vector<Eigen::Vector3f> p(static_cast<size_t>(a.shape(0)));
  if (!p.empty()) std::memcpy(p.data(), c.data(), p.size() * sizeof(Eigen::Vector3f));
  return p;
}

std::vector<Eigen::Vector3i> FacesFromArray(py::handle obj, const char* name, size_t num_vertices) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 2 || a.shape(1) != 3) ValueError(name, "expected M x 3 vertex indices, got shape " + ShapeString(a));
  if (!IsInteger(a)) ValueError(name, "expected integer vertex indices, got " + DtypeName(a));
  const auto c = Contiguous<int64_t>(a);
  std::vector<Eigen::Vector3i> f(static_cast<size_t>(a.shape(0)));
  for (size_t i = 0; i < f.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const int64_t v = c.data()[3 * i + k];
      if (v < 0 || static_cast<uint64_t>(v) >= num_vertices)
        ValueError(name, "face " + std::to_string(i) + " names vertex " + std::to_string(v) + " of " +
                             std::to_string(num_vertices));
      f[i][k] = static_cast<int>(v);
    }
  return f;
}

std::vector<uint8_t> IdsFromArray(py::handle obj, const char* name, size_t expected) {
  py::array a = AsArray(obj, name);
  if (a.ndim() != 1 || static_cast<size_t>(a.shape(0)) != expected)
    ValueError(name, "expected " + std::to_string(expected) + " class ids, got shape " + ShapeString(a));
  if (!IsInteger(a)) ValueError(name, "expected integer class ids, got " + DtypeName(a));
  const auto c = Contiguous<int64_t>(a);
  std::vector<uint8_t> ids(expected);
  for (size_t i = 0; i < expected; ++i) {
    const int64_t v = c.data()[i];
    if (v < 0 || v > 11) ValueError(name, "class id " + std::to_string(v) + " at " + std::to_string(i) + " is outside 0..11");
    ids[i] = static_cast<uint8_t>(v);
  }
  return ids;
}

namespace {
// The Frame whose image `data` is, when obj is an array viewing it (base = the Frame).
const Frame* ViewedFrame(py::handle obj) {
  if (!py::isinstance<py::array>(obj)) return nullptr;
  const py::array a = py::reinterpret_borrow<py::array>(obj);
  const py::handle base = a.base();
  if (!base || !py::isinstance<Frame>(base)) return nullptr;
  return &base.cast<const Frame&>();
}
}  // namespace

const DepthImage& DepthRef(py::handle obj, const char* name, DepthImage* storage) {
  if (const Frame* f = ViewedFrame(obj)) {
    const py::array a = py::reinterpret_borrow<py::array>(obj);
    const DepthImage& d = f->view.depth;
    if (!d.empty() && a.data() == static_cast<const void*>(d.data()) && a.ndim() == 2 && a.shape(0) == d.height() &&
        a.shape(1) == d.width() && a.strides(1) == sizeof(float) && a.dtype().is(py::dtype::of<float>()))
      return d;
  }
  *storage = DepthFromArray(obj, name);
  return *storage;
}

const LabelImage& LabelsRef(py::handle obj, const char* name, LabelImage* storage) {
  if (const Frame* f = ViewedFrame(obj)) {
    const py::array a = py::reinterpret_borrow<py::array>(obj);
    const LabelImage& l = f->view.labels;
    if (!l.empty() && a.data() == static_cast<const void*>(l.data()) && a.ndim() == 2 && a.shape(0) == l.height() &&
        a.shape(1) == l.width() && a.strides(1) == 1) {
      uint8_t most = 0;
      for (uint8_t v : l.vec()) most = std::max(most, v);
      if (most <= ClassTable::kBackground) return l;  // nothing to map
    }
  }
  *storage = LabelsFromArray(obj, name);
  for (uint8_t& v : storage->vec()) v = ClassTable::ToChallengeId(v);
  return *storage;
}

PinholeCamera CameraFromK(py::handle K, int width, int height, const char* name) {
  py::array a = AsArray(K, name);
  if (a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) ValueError(name, "expected a 3 x 3 matrix, got shape " + ShapeString(a));
  if (!IsFloat(a) && !IsInteger(a)) ValueError(name, "expected numbers, got " + DtypeName(a));
  const auto c = Contiguous<double>(a);
  const double* k = c.data();
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(k[i])) ValueError(name, "holds a non-finite value");
  if (k[1] != 0 || k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1)
    ValueError(name, "expected a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)");
  if (!(k[0] > 0) || !(k[4] > 0)) ValueError(name, "focal lengths must be > 0");
  return PinholeCamera(k[0], k[4], k[2], k[5], width, height);
}

Rigid3d PoseFromArray(py::handle T, const char* name) {
  py::array a = AsArray(T, name);
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4) ValueError(name, "expected a 4 x 4 matrix, got shape " + ShapeString(a));
  if (!IsFloat(a) && !IsInteger(a)) ValueError(name, "expected numbers, got " + DtypeName(a));
  const auto c = Contiguous<double>(a);
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int col = 0; col < 4; ++col) m(r, col) = c.data()[4 * r + col];
  try {
    return Rigid3d::FromMatrix4(m, name, 1e-6);
  } catch (const Error& e) {
    throw py::value_error(e.what());
  }
}

py::array KArray(const PinholeCamera& c) {
  std::vector<double> k = {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
  return OwningArray<double>(std::move(k), {3, 3});
}

py::array PoseArray(const Rigid3d& T) {
  const Eigen::Matrix4d m = T.Matrix4();
  std::vector<double> v(16);
  for (int r = 0; r < 4; ++r)
    for (int col = 0; col < 4; ++col) v[4 * r + col] = m(r, col);
  return OwningArray<double>(std::move(v), {4, 4});
}

py::tuple MeshTuple(TriangleMesh&& mesh) {
  const py::ssize_t nv = static_cast<py::ssize_t>(mesh.vertices.size());
  const py::ssize_t nf = static_cast<py::ssize_t>(mesh.faces.size());
  std::vector<uint8_t> labels = std::move(mesh.vertex_labels);
  if (labels.size() != static_cast<size_t>(nv)) labels.assign(static_cast<size_t>(nv), 0);
  return py::make_tuple(OwningArray<float>(std::move(mesh.vertices), {nv, 3}),
                        OwningArray<int32_t>(std::move(mesh.faces), {nf, 3}),
                        OwningArray<uint8_t>(std::move(labels), {nv}));
}

py::object JsonToPython(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

}  // namespace geosem::python
