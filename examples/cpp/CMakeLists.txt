# A C++ program that uses an installed sospnp (see README.md here for the exact commands):
#   cmake -S examples/cpp -B build/example -DCMAKE_PREFIX_PATH="<sospnp prefix>;<Eigen prefix>"
# or, without installing, -DSOSPNP_SOURCE_DIR=<repo root> to use add_subdirectory.
cmake_minimum_required(VERSION 3.18)
project(sospnp_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
if(SOSPNP_SOURCE_DIR)
  add_subdirectory(${SOSPNP_SOURCE_DIR} sospnp)
else()
  find_package(sospnp REQUIRED)
endif()
add_executable(example example.cc)
target_link_libraries(example PRIVATE sospnp::sospnp)
