// The geosem Python module (built as geosem/_geosem; geosem/__init__.py re-exports it).
// The same library as the CLI, no second implementation: docs/python.md.
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "geosem/core/error.h"

PYBIND11_MODULE(_geosem, m) {
  namespace py = pybind11;
  m.doc() = "geosem: semantic 3D maps from stereo (the C++ library's Python module; docs/python.md)";
  m.attr("__version__") = geosem::python::kVersion;
  // geosem::Error (bad input or configuration; the CLI's one-line message) -> geosem.Error.
  static py::exception<geosem::Error> error(m, "Error", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const geosem::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  geosem::python::BindIo(m);
  geosem::python::BindPerception(m);
  geosem::python::BindMapping(m);
#ifdef GEOSEM_HAVE_TORCH
  m.attr("HAVE_NETWORK") = true;
#else
  m.attr("HAVE_NETWORK") = false;
#endif
}
