cmake_minimum_required(VERSION 3.25)
project(cpo VERSION 0.1.0 DESCRIPTION "Causal Policy Optimization toolchain" LANGUAGES CXX)

option(CPO_BUILD_TESTS "Build GoogleTest unit/end-to-end tests and benchmarks" ON)
option(CPO_WITH_MPI "Build MPI-parallel training (not used yet)" OFF)
option(CPO_WERROR "Treat compiler warnings as errors (scripts/test.sh turns this on)" OFF)
option(CPO_BUILD_FUZZERS "Build the libFuzzer targets of tests/fuzz with ASan + UBSan (Clang; scripts/fuzz.sh)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Every dependency is a Debian -dev package; nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(box2d 2.4 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ODE REQUIRED IMPORTED_TARGET ode)
pkg_check_modules(LCM IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen)
if(LCM_FOUND AND LCM_GEN)
  set(_cpo_lcm_default ON)
else()
  set(_cpo_lcm_default OFF)
endif()
option(CPO_WITH_LCM "Build the LCM deployment transport (default ON when liblcm and lcm-gen are found)" ${_cpo_lcm_default})
if(CPO_WITH_LCM AND NOT (LCM_FOUND AND LCM_GEN))
  message(FATAL_ERROR "CPO_WITH_LCM=ON but liblcm-dev (pkg-config lcm) or lcm-gen (liblcm-bin) is missing")
endif()

if(CPO_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CPO_BUILD_FUZZERS needs Clang with libFuzzer (CXX=clang++-14; Debian: clang-14, libclang-rt-14-dev)")
  endif()
  # Everything the targets link is instrumented: coverage for libFuzzer, and the sanitizers.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# Eigen's products and vectorized functions are most of training's time; compiled for the
# machine's own vector units (AVX2/AVX-512 + FMA here) they run ~4x faster than at the SSE2
# baseline (issue 13). Applied to every target, so each Eigen instantiation is compiled one way.
# -ffp-contract=off keeps scalar code (env physics, statistics) free of compiler-made FMAs, so it
# computes what it did at the baseline; only Eigen's explicitly vectorized kernels change.
# Turn off for binaries that must run on another CPU.
option(CPO_NATIVE "Compile for this machine's CPU (-march=native)" ON)
if(CPO_NATIVE)
  add_compile_options(-march=native -ffp-contract=off)
endif()

add_library(cpo_warnings INTERFACE)
target_compile_options(cpo_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${CPO_WERROR}>:-Werror>)
if(CPO_NATIVE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 flags Eigen's AVX-512 packets (_mm512_undefined_pd in its own avx512fintrin.h) as
  # (maybe-)uninitialized, a false positive fixed in GCC 13 (GCC bug 105593).
  target_compile_options(cpo_warnings INTERFACE -Wno-uninitialized -Wno-maybe-uninitialized)
endif()

include(cmake/CpoModules.cmake)

# The core library, one module per lib/ folder (lower modules first). Apps and tests link cpo::cpo.
cpo_module(core    DEPS nlohmann_json::nlohmann_json spdlog::spdlog Eigen3::Eigen Threads::Threads CLI11::CLI11)
cpo_module(nn      DEPS cpo_core)
# Adam's per-element loop vectorizes only when std::sqrt need not set errno (sqrt of a second
# moment is never negative); the operations, hence the values, are the same (issue 13).
set_source_files_properties(${PROJECT_SOURCE_DIR}/lib/nn/optim.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
cpo_module(scm     DEPS cpo_nn)
cpo_module(rl      DEPS cpo_scm)
cpo_module(explain DEPS cpo_rl)
cpo_module(eval    DEPS cpo_explain)

# Environment families register themselves by name (static registrars), so they are linked whole.
cpo_env_family(classic      DEPS cpo_rl)
cpo_env_family(driving      DEPS cpo_rl box2d::box2d)
cpo_env_family(manipulation DEPS cpo_rl PkgConfig::ODE)
cpo_env_family(navigation   DEPS cpo_rl box2d::box2d)
# cpo-deploy builds the navigation policy's observation with the navigation tier's own feature code.
cpo_module(deploy  DEPS cpo_eval "$<LINK_LIBRARY:WHOLE_ARCHIVE,cpo_env_navigation>" $<$<BOOL:${CPO_WITH_LCM}>:PkgConfig::LCM>)
# The LCM message types (lcm/cpo_deploy/*.lcm) are generated into the build tree by lcm-gen -x
# at build time; cpo_lcm_types carries their include directory (and the source root, for the
# envs/navigation headers the decoders fill), so the fuzz build can compile the decoders alone.
if(CPO_WITH_LCM)
  file(GLOB _cpo_lcm_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/lcm/cpo_deploy/*.lcm)
  set(_cpo_lcm_out ${PROJECT_BINARY_DIR}/lcm_gen)
  set(_cpo_lcm_headers "")
  foreach(file IN LISTS _cpo_lcm_files)
    get_filename_component(type ${file} NAME_WE)
    list(APPEND _cpo_lcm_headers ${_cpo_lcm_out}/cpo_deploy/${type}.hpp)
  endforeach()
  add_custom_command(OUTPUT ${_cpo_lcm_headers}
                     COMMAND ${LCM_GEN} -x --cpp-hpath ${_cpo_lcm_out} ${_cpo_lcm_files}
                     DEPENDS ${_cpo_lcm_files}
                     COMMENT "lcm-gen -x: the cpo_deploy LCM message types")
  add_custom_target(cpo_lcm_generate DEPENDS ${_cpo_lcm_headers})
  add_library(cpo_lcm_types INTERFACE)
  target_include_directories(cpo_lcm_types INTERFACE ${_cpo_lcm_out} ${PROJECT_SOURCE_DIR})
  target_link_libraries(cpo_lcm_types INTERFACE PkgConfig::LCM)
  target_compile_definitions(cpo_lcm_types INTERFACE CPO_WITH_LCM=1)
  add_dependencies(cpo_lcm_types cpo_lcm_generate)
  target_link_libraries(cpo_deploy PUBLIC cpo_lcm_types)
  add_dependencies(cpo_deploy cpo_lcm_generate)
else()
  # The decoders need the generated types; without LCM the module has no LCM code.
  set_source_files_properties(${PROJECT_SOURCE_DIR}/lib/deploy/lcm_messages.cpp PROPERTIES HEADER_FILE_ONLY ON)
endif()

add_library(cpo_all INTERFACE)
target_link_libraries(cpo_all INTERFACE cpo_deploy ${CPO_ENV_LIBRARIES})
add_library(cpo::cpo ALIAS cpo_all)

# Apps: every apps/<name>/main.cpp becomes the executable <name>.
file(GLOB _cpo_app_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/apps/*)
foreach(dir IN LISTS _cpo_app_dirs)
  if(EXISTS ${dir}/main.cpp)
    get_filename_component(app ${dir} NAME)
    file(GLOB _app_sources CONFIGURE_DEPENDS ${dir}/*.cpp)
    add_executable(${app} ${_app_sources})
    target_link_libraries(${app} PRIVATE cpo::cpo CLI11::CLI11 cpo_warnings)
    set_target_properties(${app} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
    list(APPEND CPO_APPS ${app})
  endif()
endforeach()

if(CPO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CPO_BUILD_TESTS OR CPO_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
