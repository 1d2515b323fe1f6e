// The geosem Python module (built as geosem/_geosem; geosem/__init__.py re-exports it).
// The same library as the CLI, no second implementation: docs/python.md.
#include <pybind11/pybind11.h>

#include "geosem/core/allocator.h"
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
  m.def("keep_freed_memory", &geosem::KeepFreedMemory,
        R"(Makes this process keep the memory it frees for its next allocations (glibc: mmap threshold
32 MiB, no trimming), as the geosem command does (core/allocator.h). A frame's buffers are then
reused instead of page-faulted in again: with two networks alternating in one process a call
measured 41-50 ms instead of 105-131 ms (docs/net.md). Process-wide; call once at start.
Returns True when it took effect.)");
  geosem::python::BindIo(m);
  geosem::python::BindPerception(m);
  geosem::python::BindMapping(m);
#ifdef GEOSEM_HAVE_TORCH
  m.attr("HAVE_NETWORK") = true;
#else
  m.attr("HAVE_NETWORK") = false;
#endif
}
