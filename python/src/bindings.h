// The parts of the geosem Python module (python/src/module.cc assembles them).
#pragma once

#include <pybind11/pybind11.h>

#include <string>

#include "geosem/core/frame.h"

namespace geosem::python {
namespace py = pybind11;

void BindIo(py::module_& m);          // Error, class table, PLY, _dmap.bin, Sequence / Frame
void BindPerception(py::module_& m);  // stereo, Predictor
void BindMapping(py::module_& m);     // Mapper, Pipeline, eval_mesh

// A stereo pair of arrays (bind_perception.cc): see geosem.stereo.
StereoFrame PairFromArrays(py::handle left, py::handle right, py::handle K, double baseline_m, py::handle cam_from_world,
                           py::handle right_cam_from_world);

// geosem.Frame: one view of a sequence; the arrays it hands out are views of its own images,
// and arrays that view them are taken back without a copy (convert.h DepthRef / LabelsRef).
struct Frame {
  View view;
  std::string name;
};

inline constexpr const char* kVersion = "0.1.0";

}  // namespace geosem::python
