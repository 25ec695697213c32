# tests/fuzz/fuzz_<name>.cpp: one libFuzzer target per loader (DESIGN.md: hostile input never
# crashes). With CPO_BUILD_FUZZERS (Clang; scripts/fuzz.sh) each becomes fuzz_<name>, linked with
# libFuzzer, ASan and UBSan. With CPO_BUILD_TESTS each also becomes replay_<name>, which the
# normal build's ctest runs over the regression corpus corpus/<name>/.
set(_fuzz_libs_config cpo_rl "$<LINK_LIBRARY:WHOLE_ARCHIVE,cpo_env_classic>")
set(_fuzz_libs_scm_spec cpo_scm)
set(_fuzz_libs_csv cpo_scm)
set(_fuzz_libs_archive cpo_nn)
# The eval-document reader is two files of lib/eval that need only core: compiled in directly, so
# the fuzz build does not build rl and explain for them.
set(_fuzz_libs_eval_document cpo_core)
set(_fuzz_sources_eval_document ${PROJECT_SOURCE_DIR}/lib/eval/comparison.cpp ${PROJECT_SOURCE_DIR}/lib/eval/statistics.cpp)
# The serial link's parsers (issue 18): their few files of lib/deploy and the LDS-01 codec, not the
# whole deploy module (which links the navigation tier and Box2D).
set(_fuzz_libs_dynamixel_status cpo_core)
set(_fuzz_sources_dynamixel_status ${PROJECT_SOURCE_DIR}/lib/deploy/dynamixel.cpp ${PROJECT_SOURCE_DIR}/lib/deploy/opencr.cpp
    ${PROJECT_SOURCE_DIR}/lib/deploy/serial_port.cpp ${PROJECT_SOURCE_DIR}/lib/deploy/target.cpp)
set(_fuzz_libs_lds_stream cpo_core)
set(_fuzz_sources_lds_stream ${PROJECT_SOURCE_DIR}/lib/deploy/lds_stream.cpp ${PROJECT_SOURCE_DIR}/envs/navigation/lds01.cpp)

# The audit trace's reader (cpo-deploy --replay) needs only core; the LCM decoders only the
# generated types (both compiled in directly, like the eval document's reader).
set(_fuzz_libs_trace cpo_core)
set(_fuzz_sources_trace ${PROJECT_SOURCE_DIR}/lib/deploy/trace.cpp)
if(CPO_WITH_LCM)
  set(_fuzz_libs_lcm_messages cpo_core cpo_lcm_types)
  set(_fuzz_sources_lcm_messages ${PROJECT_SOURCE_DIR}/lib/deploy/lcm_messages.cpp)
else()
  set(_fuzz_skip_lcm_messages ON)
endif()

file(GLOB _fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src IN LISTS _fuzz_sources)
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "^fuzz_" "" target ${name})
  if(_fuzz_skip_${target})
    continue()
  endif()
  if(NOT DEFINED _fuzz_libs_${target})
    message(FATAL_ERROR "tests/fuzz: set _fuzz_libs_${target} to the libraries ${name}.cpp needs")
  endif()
  if(CPO_BUILD_FUZZERS)
    add_executable(${name} ${src} ${_fuzz_sources_${target}})
    target_link_libraries(${name} PRIVATE ${_fuzz_libs_${target}} cpo_warnings)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})  # envs/... headers
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  endif()
  if(CPO_BUILD_TESTS)
    add_executable(replay_${target} ${src} ${_fuzz_sources_${target}} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    target_link_libraries(replay_${target} PRIVATE ${_fuzz_libs_${target}} cpo_warnings)
    target_include_directories(replay_${target} PRIVATE ${PROJECT_SOURCE_DIR})
    add_test(NAME fuzz_corpus.${target} COMMAND replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
    set_tests_properties(fuzz_corpus.${target} PROPERTIES LABELS fuzz TIMEOUT 60)
  endif()
endforeach()
