find_package(GTest REQUIRED)
include(GoogleTest)

# Suites that run a simulator against the wall clock (the serial and LCM hardware-in-the-loop
# tests: cpo-robot-sim over ptys, cpo-deploy at 10 Hz with 20-60 ms link timeouts) run alone
# (RUN_SERIAL): beside a CPU-bound test on a 2-core machine they miss deadlines that a robot's
# own computer would not, and the run they drive stops being the one they check. Their label is
# `<module>-realtime`, so `ctest -L deploy` and `ctest -L realtime` both select them.
set(_cpo_realtime_suites SerialTarget DeploySerial DeployLcm RobotSimApp RobotSimWireLog)
list(TRANSFORM _cpo_realtime_suites APPEND ".*" OUTPUT_VARIABLE _cpo_realtime_patterns)
list(JOIN _cpo_realtime_patterns ":" _cpo_realtime_filter)
function(cpo_discover_tests target label)
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${_cpo_realtime_filter}"
                       PROPERTIES LABELS ${label})
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "${_cpo_realtime_filter}"
                       PROPERTIES LABELS ${label}-realtime RUN_SERIAL TRUE)
endfunction()

# tests/<module>/*_test.cpp -> one executable test_<module>, linked against what it tests only,
# so each module's tests build as soon as that module does.
set(_cpo_test_modules core nn scm rl explain eval deploy)
foreach(module IN LISTS _cpo_test_modules)
  file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp)
  if(_sources)
    add_executable(test_${module} ${_sources})
    target_link_libraries(test_${module} PRIVATE cpo_${module} GTest::gtest GTest::gtest_main cpo_warnings)
    target_compile_definitions(test_${module} PRIVATE CPO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
    cpo_discover_tests(test_${module} ${module})
  endif()
endforeach()

# tests/envs/<family>/*_test.cpp -> test_env_<family>.
file(GLOB _env_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/envs/*)
foreach(dir IN LISTS _env_dirs)
  get_filename_component(family ${dir} NAME)
  file(GLOB _sources CONFIGURE_DEPENDS ${dir}/*_test.cpp)
  if(_sources AND TARGET cpo_env_${family})
    add_executable(test_env_${family} ${_sources})
    # cpo_explain: env tests also run the explainer and the causal screen on the env.
    target_link_libraries(test_env_${family} PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,cpo_env_${family}>" cpo_explain
                          GTest::gtest GTest::gtest_main cpo_warnings)
    target_compile_definitions(test_env_${family} PRIVATE CPO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
    cpo_discover_tests(test_env_${family} env)
  endif()
endforeach()

# tests/e2e/*_test.cpp drive the built binaries (CPO_BIN_DIR) as a user would.
file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/e2e/*_test.cpp)
if(_sources)
  add_executable(test_e2e ${_sources})
  target_link_libraries(test_e2e PRIVATE cpo::cpo GTest::gtest GTest::gtest_main cpo_warnings)
  target_compile_definitions(test_e2e PRIVATE CPO_BIN_DIR="${PROJECT_BINARY_DIR}/bin"
                             CPO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CPO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  if(CPO_APPS)
    add_dependencies(test_e2e ${CPO_APPS})
  endif()
  cpo_discover_tests(test_e2e e2e)
endif()

# tests/bench/*.cpp -> bench_<name> (Google Benchmark; figures, not tests; not run by ctest).
find_package(benchmark REQUIRED)
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
foreach(src IN LISTS _benches)
  get_filename_component(name ${src} NAME_WE)
  # bench/<module>_*.cpp links only that module (or env family), like the unit tests.
  string(REGEX REPLACE "_.*" "" prefix ${name})
  if(TARGET cpo_${prefix})
    set(_bench_lib cpo_${prefix})
  elseif(TARGET cpo_env_${prefix})
    set(_bench_lib "$<LINK_LIBRARY:WHOLE_ARCHIVE,cpo_env_${prefix}>")
  else()
    set(_bench_lib cpo::cpo)
  endif()
  add_executable(bench_${name} ${src})
  target_link_libraries(bench_${name} PRIVATE ${_bench_lib} benchmark::benchmark cpo_warnings)
  target_compile_definitions(bench_${name} PRIVATE CPO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endforeach()
