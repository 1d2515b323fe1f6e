# The geosem binary: main.cc plus every cmd_*.cc (each registers one subcommand).
file(GLOB GEOSEM_CMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cc)
add_executable(geosem main.cc ${GEOSEM_CMD_SOURCES})
set(GEOSEM_APP_DEPS)
foreach(mod core io synth stereo filter map integrate mesh net eval maptools netexp pipeline mapexp report)
  if(TARGET geosem_${mod})
    list(APPEND GEOSEM_APP_DEPS geosem_${mod})
  endif()
endforeach()
target_link_libraries(geosem PRIVATE geosem_options ${GEOSEM_APP_DEPS} CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(geosem PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# The binary lands at build/geosem.
set_target_properties(geosem PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# The report viewer bundle (web/), when npm was found: built before the binary, whose default
# --viewer-js is build/web/viewer.js.
# Only cmd_report.cc sees the definitions, so switching GEOSEM_WEB recompiles one file.
if(TARGET geosem_web)
  add_dependencies(geosem geosem_web)
  set_property(SOURCE cmd_report.cc APPEND PROPERTY COMPILE_DEFINITIONS GEOSEM_WEB_BUNDLE="${GEOSEM_WEB_BUNDLE}")
elseif(NOT GEOSEM_WEB)
  set_property(SOURCE cmd_report.cc APPEND PROPERTY COMPILE_DEFINITIONS GEOSEM_WEB_OFF=1)
endif()
# Command-level tests (shell scripts driving the binary).
if(GEOSEM_BUILD_TESTS)
  add_test(NAME cli/run_killed COMMAND bash ${PROJECT_SOURCE_DIR}/tests/run_killed.sh $<TARGET_FILE:geosem>)
  set_tests_properties(cli/run_killed PROPERTIES TIMEOUT 300 LABELS cli)
  add_test(NAME cli/reliability COMMAND bash ${PROJECT_SOURCE_DIR}/tests/reliability.sh $<TARGET_FILE:geosem>
           ${GEOSEM_SHARED_DATA})
  set_tests_properties(cli/reliability PROPERTIES TIMEOUT 600 LABELS cli)
  add_test(NAME cli/symlinks COMMAND bash ${PROJECT_SOURCE_DIR}/tests/symlinks.sh $<TARGET_FILE:geosem>)
  set_tests_properties(cli/symlinks PROPERTIES TIMEOUT 900 LABELS cli)
  add_test(NAME cli/maps COMMAND bash ${PROJECT_SOURCE_DIR}/tests/maps.sh $<TARGET_FILE:geosem>)
  set_tests_properties(cli/maps PROPERTIES TIMEOUT 300 LABELS cli)
  # Settings declared once: run's and fuse's --help and the Python Mapper's docstring agree.
  add_test(NAME cli/options_once COMMAND bash ${PROJECT_SOURCE_DIR}/tests/options_once.sh $<TARGET_FILE:geosem>
           ${PROJECT_BINARY_DIR}/python)
  set_tests_properties(cli/options_once PROPERTIES TIMEOUT 120 LABELS cli)
  if(GEOSEM_WITH_TORCH)
    # Data-parallel training: 2 processes over Gloo train as 1 process of twice the batch.
    add_test(NAME cli/distributed COMMAND bash ${PROJECT_SOURCE_DIR}/tests/distributed.sh $<TARGET_FILE:geosem>)
    set_tests_properties(cli/distributed PROPERTIES TIMEOUT 300 LABELS cli)
    # The GPU run's script, dry-run on the CPU with tiny sizes against this build.
    add_test(NAME cli/gpu_train_dry_run COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/gpu_train.sh --dry-run)
    set_tests_properties(cli/gpu_train_dry_run PROPERTIES TIMEOUT 300 LABELS cli
                         ENVIRONMENT "GEOSEM_BUILD_DIR=${PROJECT_BINARY_DIR}")
    # Outputs of run / fuse / infer / experiment / report pinned byte for byte (per CPU signature).
    add_test(NAME cli/pinned_outputs COMMAND bash ${PROJECT_SOURCE_DIR}/tests/pinned_outputs.sh $<TARGET_FILE:geosem>)
    set_tests_properties(cli/pinned_outputs PROPERTIES TIMEOUT 900 LABELS cli)
  endif()
endif()
