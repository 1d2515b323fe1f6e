# The geosem Python module (pybind11): build/python/geosem/ after the default build, so
#   PYTHONPATH=build/python python3 -c "import geosem"
# works; `cmake --install build` puts it where Debian's python3 finds it
# (<prefix>/lib/python3.X/dist-packages/geosem; /usr/local by default). docs/python.md.
# NO_EXTRAS: no link-time optimisation (it doubles the link on 2 cores and the bindings are thin).
pybind11_add_module(geosem_python MODULE NO_EXTRAS
  src/module.cc src/convert.cc src/bind_io.cc src/bind_perception.cc src/bind_mapping.cc)
set(GEOSEM_PYTHON_DEPS geosem_pipeline geosem_maptools geosem_eval geosem_stereo geosem_io geosem_map geosem_core)
if(TARGET geosem_net)
  list(APPEND GEOSEM_PYTHON_DEPS geosem_net)
endif()
target_link_libraries(geosem_python PRIVATE geosem_options ${GEOSEM_PYTHON_DEPS} nlohmann_json::nlohmann_json)
set(GEOSEM_PYTHON_PACKAGE ${PROJECT_BINARY_DIR}/python/geosem)
set_target_properties(geosem_python PROPERTIES OUTPUT_NAME _geosem LIBRARY_OUTPUT_DIRECTORY ${GEOSEM_PYTHON_PACKAGE})
set(GEOSEM_PYTHON_FILES __init__.py __init__.pyi py.typed)
foreach(f ${GEOSEM_PYTHON_FILES})
  configure_file(geosem/${f} ${GEOSEM_PYTHON_PACKAGE}/${f} COPYONLY)
endforeach()

set(GEOSEM_PYTHON_INSTALL_DIR "lib/python3.${Python3_VERSION_MINOR}/dist-packages" CACHE STRING
    "Where cmake --install puts the geosem package (relative to CMAKE_INSTALL_PREFIX)")
install(TARGETS geosem_python LIBRARY DESTINATION ${GEOSEM_PYTHON_INSTALL_DIR}/geosem)
list(TRANSFORM GEOSEM_PYTHON_FILES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/geosem/)
install(FILES ${GEOSEM_PYTHON_FILES} DESTINATION ${GEOSEM_PYTHON_INSTALL_DIR}/geosem)

if(GEOSEM_BUILD_TESTS)
  # The module's tests (pytest; tests/python/): identity with the CLI, zero-copy views, bad input,
  # the examples of examples/python/.
  add_test(NAME python/pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python/pytest PROPERTIES TIMEOUT 900 LABELS python
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;GEOSEM_BIN=$<TARGET_FILE:geosem>;OMP_WAIT_POLICY=PASSIVE;PYTHONDONTWRITEBYTECODE=1")
endif()
