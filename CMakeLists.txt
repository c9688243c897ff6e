cmake_minimum_required(VERSION 3.18)
project(sospnp VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SOSPNP_BUILD_PYTHON "Build the Python extension (used by scikit-build-core)" OFF)
option(SOSPNP_BUILD_TESTS "Build the C++ tests" OFF)
option(SOSPNP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The portable path alone: no GNU C extensions (vector types, target attributes, builtins) and no
# intrinsics, what a compiler without them (MSVC) builds; .ci/portable tests it (src/simd/dispatch.h).
option(SOSPNP_PORTABLE "Build only the portable copy of the per-point kernels" OFF)
if(SOSPNP_PORTABLE)
  add_compile_definitions(SOSPNP_PORTABLE)
endif()

# Eigen: a system or user-provided Eigen3 first (CMAKE_PREFIX_PATH, Eigen3_DIR), else the
# headers of the cmeel-eigen wheel in the Python environment (what pip's build uses).
find_package(Eigen3 3.3 QUIET NO_MODULE)
if(NOT TARGET Eigen3::Eigen)
  find_package(Python COMPONENTS Interpreter QUIET)
  if(Python_Interpreter_FOUND)
    execute_process(
      COMMAND "${Python_EXECUTABLE}" -c "import cmeel, pathlib; print(pathlib.Path(cmeel.__file__).resolve().parent.parent / 'cmeel.prefix')"
      OUTPUT_VARIABLE SOSPNP_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
      RESULT_VARIABLE _cmeel_rc ERROR_QUIET)
    if(_cmeel_rc EQUAL 0)
      list(APPEND CMAKE_PREFIX_PATH "${SOSPNP_CMEEL_PREFIX}")
    endif()
  endif()
  find_package(Eigen3 3.3 QUIET NO_MODULE)
  if(NOT TARGET Eigen3::Eigen)
    message(FATAL_ERROR "sospnp needs Eigen 3.3 or later, and found none. Either install it "
      "(apt install libeigen3-dev, brew install eigen, conda install eigen) and, if CMake does "
      "not find it, pass -DCMAKE_PREFIX_PATH=<its prefix>; or pip install cmeel-eigen and pass "
      "-DCMAKE_PREFIX_PATH=\"$(python -m cmeel cmake)\" (the Python tried here: "
      "'${Python_EXECUTABLE}').")
  endif()
endif()

if(SOSPNP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Layers, bottom up (a layer includes only those below it; tests/python/test_layers.py checks):
#   simd/ (the one SIMD dispatcher) < linalg/ (small decompositions, compiled once per size) < parallel/ (thread pool) < sos/ (the
#   SOS engine) < geometry/ (cost, cameras, minimal solvers) < the front doors (solve_pnp.cc,
#   batch.cc) < estimation/ (RANSAC, refinement). A fixed-size template that several files use is
#   compiled once, in its own .cc, and declared extern in its header (compile time).
add_library(sospnp STATIC
  src/simd/dispatch.cc
  src/parallel/thread_pool.cc
  src/parallel/interrupt.cc
  src/linalg/symmetric_eigen.cc
  src/sos/gram.cc
  src/sos/sphere_newton.cc
  src/sos/certificate.cc
  src/sos/twin_certificate.cc
  src/sos/face_certificate.cc
  src/sos/lasserre.cc
  src/sos/relaxation.cc
  src/sos/slices.cc
  src/sos/sdp_instance_relaxation.cc
  src/sos/sdp_instance_slice.cc
  src/sos/sdp_instance_lasserre.cc
  src/sos/localized.cc
  src/sos/wedges.cc
  src/sos/depth_bound.cc
  src/geometry/camera.cc
  src/geometry/cost.cc
  src/geometry/p3p.cc
  src/geometry/gp3p.cc
  src/geometry/generalized_cost.cc
  src/geometry/line_cost.cc
  src/geometry/generalized_line_cost.cc
  src/geometry/gravity_prior.cc
  src/geometry/plane_constraints.cc
  src/geometry/p3l.cc
  src/geometry/p2p1l.cc
  src/geometry/p1p2l.cc
  src/geometry/rig.cc
  src/stages.cc
  src/status.cc
  src/solve_pnp.cc
  src/batch.cc
  src/solve_generalized_pnp.cc
  src/solve_pnpl.cc
  src/solve_generalized_pnpl.cc
  src/pnpl_batch.cc
  src/estimation/ransac.cc
  src/estimation/lo_ransac.cc
  src/estimation/estimators.cc
  src/estimation/lm.cc
  src/estimation/refine.cc
  src/estimation/generalized_ransac.cc
  src/estimation/generalized_refine.cc
  src/estimation/line_refine.cc
  src/estimation/pnpl_ransac.cc
)
add_library(sospnp::sospnp ALIAS sospnp)
if(SOSPNP_SANITIZE)  # programs that link the instrumented library (add_subdirectory, installed)
  target_link_options(sospnp INTERFACE -fsanitize=address,undefined)
endif()
target_include_directories(sospnp
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
find_package(Threads REQUIRED)
target_link_libraries(sospnp PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_options(sospnp PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)
# camera.cc: sqrt without errno, so that the point loops of the undistortion vectorise (sqrt is
# correctly rounded either way: no result changes).
set_source_files_properties(src/geometry/camera.cc PROPERTIES COMPILE_OPTIONS
                            $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>)

if(SOSPNP_BUILD_PYTHON)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC python/bindings/solve.cc python/bindings/robust.cc python/bindings/rigs.cc
                     python/bindings/pnpl.cc python/bindings/pnpl_rig.cc)
  target_link_libraries(_core PRIVATE sospnp)
  target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  install(TARGETS _core LIBRARY DESTINATION sospnp)
  # The native timing loops of bench/ (sospnp._bench), apart from the API module.
  nanobind_add_module(_bench NB_STATIC python/bindings/bench.cc)
  target_link_libraries(_bench PRIVATE sospnp)
  target_include_directories(_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  install(TARGETS _bench LIBRARY DESTINATION sospnp)
  # Type stubs generated from the compiled module, shipped beside it. A cross build cannot import
  # the module it built: it ships the stubs of a native build of the same sources instead
  # (.ci/wheels passes them as SOSPNP_CORE_STUB).
  set(SOSPNP_CORE_STUB "" CACHE FILEPATH "_core.pyi to ship instead of generating it (cross builds)")
  if(SOSPNP_CORE_STUB)
    install(FILES ${SOSPNP_CORE_STUB} DESTINATION sospnp)
  else()
    nanobind_add_stub(_core_stub MODULE _core OUTPUT _core.pyi PYTHON_PATH $<TARGET_FILE_DIR:_core>
                      DEPENDS _core)
    install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi DESTINATION sospnp)
  endif()
else()
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS sospnp EXPORT sospnpTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/sospnp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT sospnpTargets NAMESPACE sospnp:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sospnp)
  configure_package_config_file(cmake/sospnpConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/sospnpConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sospnp)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sospnpConfigVersion.cmake
    COMPATIBILITY SameMajorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sospnpConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/sospnpConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sospnp)
endif()

if(SOSPNP_BUILD_TESTS)
  enable_testing()
  foreach(_test test_core sos/test_slices sos/test_lasserre sos/test_certificate test_generalized sos/test_wedges
          sos/test_twin_certificate linalg/test_symmetric_eigen test_lm parallel/test_interrupt test_line_cost
          test_generalized_line_cost
          test_gravity_prior)
    get_filename_component(_name ${_test} NAME)
    add_executable(${_name} tests/cpp/${_test}.cc)
    target_link_libraries(${_name} PRIVATE sospnp)
    target_include_directories(${_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src
                               ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp)
  endforeach()
  add_test(NAME test_core COMMAND test_core)
  add_executable(test_cost tests/cpp/test_cost.cc)  # build_cost / eq1_cost vs direct sums
  target_link_libraries(test_cost PRIVATE sospnp)
  target_include_directories(test_cost PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp)
  add_test(NAME test_cost COMMAND test_cost)
  add_test(NAME test_slices COMMAND test_slices --no-time)
  add_test(NAME test_lasserre COMMAND test_lasserre)
  add_test(NAME test_certificate COMMAND test_certificate)
  add_test(NAME test_generalized COMMAND test_generalized)
  add_test(NAME test_wedges COMMAND test_wedges)
  add_test(NAME test_twin_certificate COMMAND test_twin_certificate)
  add_test(NAME test_symmetric_eigen COMMAND test_symmetric_eigen)
  add_test(NAME test_lm COMMAND test_lm)
  add_test(NAME test_interrupt COMMAND test_interrupt)
  add_test(NAME test_line_cost COMMAND test_line_cost)
  add_test(NAME test_generalized_line_cost COMMAND test_generalized_line_cost)
  add_test(NAME test_gravity_prior COMMAND test_gravity_prior)
  add_executable(test_camera tests/cpp/test_camera.cc)  # undistortion: round trips, SIMD copies, folds
  target_link_libraries(test_camera PRIVATE sospnp)
  target_include_directories(test_camera PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/tests/cpp)
  add_test(NAME test_camera COMMAND test_camera)
endif()
