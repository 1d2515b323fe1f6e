# net/: the multi-task network (LibTorch). Only this module includes LibTorch headers; its public
# headers (predictor.h, train.h, model_file.h) are LibTorch-free so apps and later modules compile
# without them.
if(NOT GEOSEM_WITH_TORCH)
  return()
endif()
geosem_auto_module(net DEPS geosem::stereo ${OpenCV_LIBS} TBB::tbb ZLIB::ZLIB TEST_DEPS geosem::synth geosem::eval)
target_link_libraries(geosem_net PRIVATE ${TORCH_LIBRARIES})
target_compile_definitions(geosem_net PUBLIC GEOSEM_HAVE_TORCH=1)
# NCCL for multi-GPU data-parallel training (distributed.cc); Gloo (libgloo-dev headers) otherwise.
if(GEOSEM_NCCL)
  find_path(GEOSEM_NCCL_INCLUDE nccl.h HINTS ${TORCH_INSTALL_PREFIX}/../nvidia/nccl/include ENV NCCL_INCLUDE_DIR)
  if(NOT GEOSEM_NCCL_INCLUDE)
    message(FATAL_ERROR "GEOSEM_NCCL: nccl.h not found (set NCCL_INCLUDE_DIR)")
  endif()
  target_include_directories(geosem_net PRIVATE ${GEOSEM_NCCL_INCLUDE})
  target_compile_definitions(geosem_net PRIVATE GEOSEM_NCCL=1 USE_C10D_NCCL=1)
endif()
# Tests include the internal (LibTorch) headers too.
foreach(t model train shipped_model baselines distributed)
  if(TARGET test_net_${t})
    target_link_libraries(test_net_${t} PRIVATE ${TORCH_LIBRARIES})
    set_tests_properties(net/${t} PROPERTIES TIMEOUT 900)
  endif()
endforeach()
target_compile_definitions(geosem_net PRIVATE GEOSEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(TARGET test_net_model)
  target_compile_definitions(test_net_model PRIVATE GEOSEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
