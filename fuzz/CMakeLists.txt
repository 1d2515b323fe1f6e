# libFuzzer targets for every geosem parser (docs/reliability.md), built with Debian's clang under
# ASan + UBSan. A project of its own, so that only the parsers' sources are instrumented:
#   CC=clang CXX=clang++ cmake -S fuzz -B build-fuzz -G Ninja && cmake --build build-fuzz
# scripts/fuzz.sh builds and runs them.
cmake_minimum_required(VERSION 3.18)
project(geosem_fuzz CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "geosem fuzz targets need clang (libFuzzer): CXX=clang++")
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

set(SRC ${CMAKE_CURRENT_SOURCE_DIR}/../src)
file(GLOB PARSER_SOURCES ${SRC}/geosem/core/*.cc ${SRC}/geosem/io/*.cc ${SRC}/geosem/map/*.cc)
list(FILTER PARSER_SOURCES EXCLUDE REGEX "_test\\.cc$")
list(APPEND PARSER_SOURCES ${SRC}/geosem/stereo/calib.cc ${SRC}/geosem/net/archive_check.cc)
set(SAN -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1)
add_library(geosem_parsers STATIC ${PARSER_SOURCES})
target_include_directories(geosem_parsers PUBLIC ${SRC})
target_compile_options(geosem_parsers PRIVATE ${SAN} -fsanitize=fuzzer-no-link)
target_link_libraries(geosem_parsers PUBLIC Eigen3::Eigen TBB::tbb PNG::PNG ZLIB::ZLIB nlohmann_json::nlohmann_json
                      Threads::Threads)

file(GLOB TARGETS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cc)
foreach(src ${TARGETS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${SAN} -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=address,undefined,fuzzer)
  target_link_libraries(${name} PRIVATE geosem_parsers)
endforeach()

# The model file: needs LibTorch (Debian's libtorch-dev, not instrumented; geosem's net/ model
# sources are). Off by default: it compiles LibTorch headers with clang (minutes).
option(GEOSEM_FUZZ_TORCH "Also build fuzz_model (LibTorch model files)" OFF)
if(GEOSEM_FUZZ_TORCH)
  find_package(Torch REQUIRED)
  add_executable(fuzz_model torch/fuzz_model.cc ${SRC}/geosem/net/model.cc ${SRC}/geosem/net/model_file.cc)
  target_compile_options(fuzz_model PRIVATE -fsanitize=address,undefined,fuzzer -fno-sanitize=vptr -fno-omit-frame-pointer -g -O1)
  target_link_options(fuzz_model PRIVATE -fsanitize=address,undefined,fuzzer)
  target_link_libraries(fuzz_model PRIVATE geosem_parsers ${TORCH_LIBRARIES})
endif()
