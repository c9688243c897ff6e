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

# Eigen: a system or user-provided Eigen3 first, else the headers of the cmeel-eigen wheel.
find_package(Eigen3 3.3 QUIET NO_MODULE)
if(NOT TARGET Eigen3::Eigen)
  find_package(Python COMPONENTS Interpreter REQUIRED)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c "import cmeel, pathlib; print(pathlib.Path(cmeel.__file__).resolve().parent.parent / 'cmeel.prefix')"
    OUTPUT_VARIABLE SOSPNP_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _cmeel_rc)
  if(_cmeel_rc EQUAL 0)
    list(APPEND CMAKE_PREFIX_PATH "${SOSPNP_CMEEL_PREFIX}")
  endif()
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
endif()

if(SOSPNP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_library(sospnp STATIC
  src/batch.cc
  src/camera.cc
  src/cost.cc
  src/gram.cc
  src/lasserre.cc
  src/p3p.cc
  src/ransac.cc
  src/refine_lm.cc
  src/relaxation.cc
  src/slices.cc
  src/solve_pnp.cc
  src/thread_pool.cc
)
add_library(sospnp::sospnp ALIAS sospnp)
target_include_directories(sospnp
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
find_package(Threads REQUIRED)
target_link_libraries(sospnp PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_options(sospnp PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra>)

if(SOSPNP_BUILD_PYTHON)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC python/bindings.cc python/bind_robust.cc)
  target_link_libraries(_core PRIVATE sospnp)
  target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  install(TARGETS _core LIBRARY DESTINATION sospnp)
  # Type stubs generated from the compiled module, shipped beside it.
  nanobind_add_stub(_core_stub MODULE _core OUTPUT _core.pyi PYTHON_PATH $<TARGET_FILE_DIR:_core>
                    DEPENDS _core)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi DESTINATION sospnp)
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
  add_executable(test_core tests/cpp/test_core.cc)
  target_link_libraries(test_core PRIVATE sospnp)
  target_include_directories(test_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  enable_testing()
  add_test(NAME test_core COMMAND test_core)
  add_executable(test_slices tests/cpp/test_slices.cc)
  target_link_libraries(test_slices PRIVATE sospnp)
  target_include_directories(test_slices PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  add_test(NAME test_slices COMMAND test_slices --no-time)
  add_executable(test_lasserre tests/cpp/test_lasserre.cc)
  target_link_libraries(test_lasserre PRIVATE sospnp)
  target_include_directories(test_lasserre PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  add_test(NAME test_lasserre COMMAND test_lasserre)
  add_executable(test_certificate tests/cpp/test_certificate.cc)
  target_link_libraries(test_certificate PRIVATE sospnp)
  target_include_directories(test_certificate PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  add_test(NAME test_certificate COMMAND test_certificate)
endif()
