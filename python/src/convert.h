// NumPy <-> geosem conversions for the Python module: the one place that decides which arrays
// are taken as they are, which are converted, and which are refused (docs/python.md).
//
// Out: every array the module returns owns its C++ buffer without a copy. A vector the library
// produced moves into a capsule that the array keeps alive (OwningArray); arrays of an object's
// own images (Frame.rgb) are views whose base is that object (ViewArray).
// In: the library's images own their pixels, so an input array is copied once into one: a
// memcpy for a C-contiguous array of the expected dtype, a conversion for a safe other dtype
// (float64 depth -> float32), a ValueError naming the argument otherwise.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "geosem/core/camera.h"
#include "geosem/core/geometry.h"
#include "geosem/core/image.h"
#include "geosem/core/pose.h"

namespace geosem::python {
namespace py = pybind11;

// An argument that should be an array: any object, converted or refused by the functions
// below (so a wrong one is a ValueError naming the argument, not a TypeError); shown as
// numpy.ndarray in signatures. None stays None.
struct ArrayArg {
  py::object obj;
  bool is_none() const { return obj.is_none(); }
  operator py::handle() const { return obj; }
};

static_assert(sizeof(Rgb8) == 3, "Rgb8 must be three packed bytes to be viewed as H x W x 3");
static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "Vector3f must be packed to be viewed as N x 3");
static_assert(sizeof(Eigen::Vector3i) == 3 * sizeof(int32_t), "Vector3i must be packed to be viewed as N x 3");

// Moves `v` into a capsule and returns an array of `shape` over its bytes (no copy).
template <typename Elem, typename T>
py::array OwningArray(std::vector<T>&& v, std::vector<py::ssize_t> shape) {
  auto* held = new std::vector<T>(std::move(v));
  py::capsule owner(held, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<Elem>(shape, reinterpret_cast<const Elem*>(held->data()), owner);
}

// An array of `shape` over `data`, kept alive by `base` (the Python object that owns it).
template <typename Elem>
py::array ViewArray(const Elem* data, std::vector<py::ssize_t> shape, py::handle base) {
  return py::array_t<Elem>(shape, data, base);
}

inline py::array DepthArray(DepthImage&& d) {
  const py::ssize_t h = d.height(), w = d.width();
  return OwningArray<float>(std::move(d.vec()), {h, w});
}
inline py::array LabelArray(LabelImage&& l) {
  const py::ssize_t h = l.height(), w = l.width();
  return OwningArray<uint8_t>(std::move(l.vec()), {h, w});
}
inline py::array ScoresArray(ClassScores&& s) {
  const py::ssize_t h = s.height, w = s.width, c = s.num_classes;
  return OwningArray<float>(std::move(s.data), {h, w, c});
}

// Raises ValueError("<name>: <what>").
[[noreturn]] void ValueError(const std::string& name, const std::string& what);

// The dtype's name, e.g. "uint16".
std::string DtypeName(const py::array& a);

// Inputs (copies, see above). `name` is the argument's name in errors.
DepthImage DepthFromArray(py::handle obj, const char* name);   // H x W float (float32; float64/16 converted)
ImageRgb RgbFromArray(py::handle obj, const char* name);        // H x W x 3 uint8
LabelImage LabelsFromArray(py::handle obj, const char* name);   // H x W integer ids 0..255 (validated 0..11)
ClassScores ScoresFromArray(py::handle obj, const char* name);  // H x W x C float
std::vector<Eigen::Vector3f> PointsFromArray(py::handle obj, const char* name);  // N x 3 float
std::vector<Eigen::Vector3i> FacesFromArray(py::handle obj, const char* name, size_t num_vertices);
std::vector<uint8_t> IdsFromArray(py::handle obj, const char* name, size_t expected);  // N integer ids

// The image an input array stands for, without a copy when it is a view of a geosem.Frame's own
// image (frame.depth / frame.labels passed back), else converted into *storage as above. Labels
// come back with ids above 9 mapped to 9 Background (what every mapper fuses).
const DepthImage& DepthRef(py::handle obj, const char* name, DepthImage* storage);
const LabelImage& LabelsRef(py::handle obj, const char* name, LabelImage* storage);

// K (3 x 3: fx 0 cx / 0 fy cy / 0 0 1) and an image size -> camera; ValueError otherwise.
PinholeCamera CameraFromK(py::handle K, int width, int height, const char* name = "K");
// A 4 x 4 rigid transform (rotation orthonormal, det +1, to 1e-6; last row 0 0 0 1); ValueError otherwise.
Rigid3d PoseFromArray(py::handle T, const char* name);
py::array KArray(const PinholeCamera& c);
py::array PoseArray(const Rigid3d& T);

// Arrays of a mesh's parts, each owning its buffer (the mesh's vectors are moved out).
py::tuple MeshTuple(TriangleMesh&& mesh);

// A JSON text as Python objects (json.loads).
py::object JsonToPython(const std::string& text);

}  // namespace geosem::python

namespace pybind11::detail {
template <>
struct type_caster<geosem::python::ArrayArg> {
  PYBIND11_TYPE_CASTER(geosem::python::ArrayArg, const_name("numpy.ndarray"));
  bool load(handle src, bool) {
    value.obj = reinterpret_borrow<object>(src);
    return true;
  }
  static handle cast(const geosem::python::ArrayArg& a, return_value_policy, handle) { return a.obj.inc_ref(); }
};
}  // namespace pybind11::detail
