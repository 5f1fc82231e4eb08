cmake_minimum_required(VERSION 3.18...3.31)
project(${SKBUILD_PROJECT_NAME} VERSION ${SKBUILD_PROJECT_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(CMAKE_POLICY_DEFAULT_CMP0167 NEW)
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL REQUIRED)
find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
find_package(Threads REQUIRED)

option(ANISOADAPT_SANITIZE "Build the core with -fsanitize=address,undefined" OFF)

python_add_library(_core MODULE
  cpp/bindings/module.cpp cpp/bindings/geometry.cpp
  cpp/src/mesh.cpp cpp/src/boundary.cpp cpp/src/curve.cpp cpp/src/constraints.cpp cpp/src/curve_kinds.cpp
  cpp/src/split.cpp
  cpp/src/collapse.cpp
  cpp/src/swap.cpp
  cpp/src/smooth.cpp cpp/src/reorder.cpp
  cpp/src/adapt.cpp cpp/src/parallel.cpp cpp/bindings/partition.cpp
  cpp/src/gradation.cpp
  cpp/src/relocate.cpp
  cpp/src/recovery.cpp
  cpp/src/locate.cpp cpp/bindings/locate.cpp
  cpp/src/polish.cpp cpp/src/estimate.cpp cpp/bindings/polish.cpp
  cpp/src/triangulate.cpp cpp/bindings/triangulate.cpp
  WITH_SOABI)
target_include_directories(_core PRIVATE cpp/include cpp/src)
target_link_libraries(_core PRIVATE CGAL::CGAL pybind11::headers Threads::Threads)
# CGAL's expensive checks (join_vertices scans every face) must stay off.
target_compile_definitions(_core PRIVATE CGAL_NO_ASSERTIONS CGAL_NO_PRECONDITIONS NDEBUG)
if(ANISOADAPT_SANITIZE)
  target_compile_options(_core PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(_core PRIVATE -fsanitize=address,undefined)
endif()

install(TARGETS _core DESTINATION anisoadapt)
