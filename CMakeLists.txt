cmake_minimum_required(VERSION 3.25)
project(pyroclast VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# No -march=native: the default build runs on any x86-64. No FMA contraction either, so a
# sample's arithmetic is the same on every machine (render farms mix machines).
add_compile_options(-Wall -Wextra -ffp-contract=off)

option(PYROCLAST_TESTS "Build the GoogleTest suite" ON)
option(PYROCLAST_BENCH "Build the Google Benchmark kernels" ON)
option(PYROCLAST_CLI "Build the pyroclast program" ON)
option(PYROCLAST_PYTHON "Build the Python module (nanobind; `pip install .` turns this on)" OFF)
set(PYROCLAST_SANITIZE "" CACHE STRING "Sanitizers for every target, as -fsanitize takes them (address,undefined)")
option(PYROCLAST_FUZZ "Build the fuzz targets with libFuzzer (clang only); off: as replay tests" OFF)

if(PYROCLAST_SANITIZE)
  # Any report fails the test that met it: no recovering and going on.
  add_compile_options(-fsanitize=${PYROCLAST_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${PYROCLAST_SANITIZE})
  # OpenVDB's readers load bools and enums from a file's bytes (fuzz/sanitizer_ignore.txt): no
  # UBSan inside its headers with clang; gcc has no ignore list, so the two files that read
  # OpenVDB files go without those two checks.
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_compile_options(-fsanitize-ignorelist=${CMAKE_SOURCE_DIR}/fuzz/sanitizer_ignore.txt)
  elseif(PYROCLAST_SANITIZE MATCHES "undefined")
    set_source_files_properties(src/pyroclast/points.cpp src/pyroclast/volume_grid.cpp
      PROPERTIES COMPILE_OPTIONS "-fno-sanitize=bool,enum")
  endif()
endif()
if(PYROCLAST_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PYROCLAST_FUZZ needs clang++ (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage for libFuzzer in the library too, not only in the targets.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# oneTBB before OpenVDB: OpenVDB's FindTBB defines TBB::tbb too (see the Debian stack notes).
find_package(TBB CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(tomlplusplus CONFIG REQUIRED)
if(PYROCLAST_CLI)
  find_package(CLI11 CONFIG REQUIRED)
endif()
find_package(Imath CONFIG REQUIRED)
find_package(hwy CONFIG REQUIRED)
# OpenColorIO through pkg-config: Debian's CMake config lies in /usr/share/cmake and works
# out its prefix from there as "/", naming /include for the headers.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OpenColorIO REQUIRED IMPORTED_TARGET OpenColorIO>=2.1)
# Debian's OpenVDB has no CMake config: its FindOpenVDB module lives in the library folder.
list(APPEND CMAKE_MODULE_PATH /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB)
find_package(OpenVDB REQUIRED COMPONENTS openvdb)

# Debian's OpenImageIO target names /usr/include/opencv4, which does not exist without OpenCV.
get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
list(FILTER _oiio_inc EXCLUDE REGEX "opencv")
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "${_oiio_inc}" INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "")

add_library(pyroclast_lib STATIC
  src/pyroclast/noise.cpp
  src/pyroclast/noise_simd.cpp
  src/pyroclast/displacement_map.cpp
  src/pyroclast/displacement_map_simd.cpp
  src/pyroclast/puff.cpp
  src/pyroclast/density_source.cpp
  src/pyroclast/medium.cpp
  src/pyroclast/memory.cpp
  src/pyroclast/scene.cpp
  src/pyroclast/scene_file.cpp
  src/pyroclast/scene_keys.cpp
  src/pyroclast/scene_warnings.cpp
  src/pyroclast/camera.cpp
  src/pyroclast/light_cache.cpp
  src/pyroclast/light_cache_simd.cpp
  src/pyroclast/raymarcher.cpp
  src/pyroclast/render.cpp
  src/pyroclast/image.cpp
  src/pyroclast/image_io.cpp
  src/pyroclast/preview.cpp
  src/pyroclast/volume_grid.cpp
  src/pyroclast/bake.cpp
  src/pyroclast/animation.cpp
  src/pyroclast/points.cpp
  src/pyroclast/sphere_bvh.cpp
  src/pyroclast/blackbody.cpp
  src/pyroclast/phase.cpp
  src/pyroclast/phase_simd.cpp
  src/pyroclast/light.cpp
  src/pyroclast/light_simd.cpp
  src/pyroclast/sky.cpp
  src/pyroclast/sky_cache.cpp
  src/pyroclast/multiple_scattering.cpp
  src/pyroclast/pipeline.cpp
  src/pyroclast/display.cpp
)
target_include_directories(pyroclast_lib PUBLIC src)
target_compile_definitions(pyroclast_lib PUBLIC PYROCLAST_VERSION="${PROJECT_VERSION}")
target_link_libraries(pyroclast_lib PUBLIC TBB::tbb Imath::Imath tomlplusplus::tomlplusplus hwy::hwy
  PRIVATE OpenImageIO::OpenImageIO OpenVDB::openvdb PkgConfig::OpenColorIO)
set_target_properties(pyroclast_lib PROPERTIES OUTPUT_NAME pyroclast POSITION_INDEPENDENT_CODE ON)

if(PYROCLAST_CLI)
  add_executable(pyroclast src/cmd/main.cpp src/cmd/progress.cpp)
  target_link_libraries(pyroclast PRIVATE pyroclast_lib CLI11::CLI11)
  set_target_properties(pyroclast PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endif()

if(PYROCLAST_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
    OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_pyroclast NB_STATIC python/src/module.cpp)
  target_link_libraries(_pyroclast PRIVATE pyroclast_lib)
  install(TARGETS _pyroclast LIBRARY DESTINATION pyroclast)
endif()

if(PYROCLAST_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB _tests CONFIGURE_DEPENDS src/pyroclast/*_test.cpp)
  add_executable(pyroclast_tests ${_tests})
  target_link_libraries(pyroclast_tests PRIVATE pyroclast_lib OpenImageIO::OpenImageIO GTest::gtest_main)
  target_compile_definitions(pyroclast_tests PRIVATE
    PYROCLAST_SPEC_DIR="${CMAKE_SOURCE_DIR}/spec"
    PYROCLAST_SCENES_DIR="${CMAKE_SOURCE_DIR}/scenes"
    PYROCLAST_DOCS_DIR="${CMAKE_SOURCE_DIR}/docs")
  gtest_discover_tests(pyroclast_tests DISCOVERY_TIMEOUT 60)
  if(PYROCLAST_CLI)
    add_test(NAME cli COMMAND ${CMAKE_SOURCE_DIR}/src/cmd/cli_test.sh $<TARGET_FILE:pyroclast>)
  endif()
endif()

# Fuzz targets (fuzz/README.md): libFuzzer programs in a PYROCLAST_FUZZ build; in every other
# build the same targets replay the seed corpus and the crashers found, as tests.
set(_fuzz_targets scene set frames points_csv points_vdb volume)
foreach(_name IN LISTS _fuzz_targets)
  if(_name MATCHES "^points_(.*)")
    set(_src fuzz/fuzz_points.cpp)
    set(_defs PYROCLAST_FUZZ_EXT=".${CMAKE_MATCH_1}")
  else()
    set(_src fuzz/fuzz_${_name}.cpp)
    set(_defs "")
  endif()
  if(PYROCLAST_FUZZ)
    add_executable(fuzz_${_name} ${_src} fuzz/fuzz_input.cpp)
    target_link_options(fuzz_${_name} PRIVATE -fsanitize=fuzzer)
  elseif(PYROCLAST_TESTS)
    add_executable(fuzz_${_name} ${_src} fuzz/fuzz_input.cpp fuzz/replay_main.cpp)
    set(_inputs ${CMAKE_SOURCE_DIR}/fuzz/corpus/${_name})
    if(EXISTS ${CMAKE_SOURCE_DIR}/fuzz/crashers/${_name})
      list(APPEND _inputs ${CMAKE_SOURCE_DIR}/fuzz/crashers/${_name})
    endif()
    if(PYROCLAST_SANITIZE MATCHES "address")
      list(APPEND _inputs --skip-prefix oom-)
    endif()
    add_test(NAME fuzz_${_name} COMMAND fuzz_${_name} ${_inputs})
    # An input that once hung must now finish: well within this, even under the sanitizers.
    set_tests_properties(fuzz_${_name} PROPERTIES TIMEOUT 120
      ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_SOURCE_DIR}/fuzz/lsan.supp;ASAN_OPTIONS=allocator_may_return_null=1")
  else()
    continue()
  endif()
  target_compile_definitions(fuzz_${_name} PRIVATE ${_defs})
  target_link_libraries(fuzz_${_name} PRIVATE pyroclast_lib)
  set_target_properties(fuzz_${_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()

if(PYROCLAST_BENCH)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(pyroclast_bench bench/kernels.cpp)
  target_link_libraries(pyroclast_bench PRIVATE pyroclast_lib benchmark::benchmark_main)
  add_executable(pyroclast_dense_density bench/dense_density.cpp)
  target_link_libraries(pyroclast_dense_density PRIVATE pyroclast_lib)
endif()
