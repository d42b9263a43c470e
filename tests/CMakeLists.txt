# Tests mirror the source tree: tests/core -> gsh_core, tests/io -> gsh_io,
# tests/data -> the data-driven suites over ../shared/data (label "data").
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(gsh_test_support INTERFACE)
target_include_directories(gsh_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(gsh_test_support INTERFACE
  GSH_SHARED_DATA_DIR="${GSH_SHARED_DATA_DIR}"
  GSH_FIXTURES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")

set(GSH_TEST_ENV "")
if(GSH_SANITIZE STREQUAL "address")
  set(GSH_TEST_ENV "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sanitizer.supp")
elseif(GSH_SANITIZE STREQUAL "thread")
  set(GSH_TSAN_OPTIONS "second_deadlock_stack=1:suppressions=${CMAKE_CURRENT_SOURCE_DIR}/tsan.supp")
  set(GSH_TEST_ENV "TSAN_OPTIONS=${GSH_TSAN_OPTIONS}:halt_on_error=1")
endif()

# The tests that run gRPC: under ThreadSanitizer their reports go to log files instead of failing
# them, and TsanLogs.NoRaceBetweenAccessesOfOurCode judges the logs (tests/tsan/own_races.py):
# Debian's gRPC is not built with TSan, so races inside it are reported by the hundred.
set(GSH_TSAN_GRPC_TESTS server_concurrency_test)
set(GSH_TSAN_LOG_DIR ${CMAKE_CURRENT_BINARY_DIR}/tsan-logs)

# One executable per *_test.cpp file, so a change rebuilds one test only.
function(gsh_add_tests folder label)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE ${ARGN} gsh_test_support GTest::gtest GTest::gtest_main)
    gsh_target_warnings(${name})
    # One label only: gtest_discover_tests flattens a list into its PROPERTIES. ctest -L takes a
    # regular expression, so "core_concurrency" answers both -L core and -L concurrency.
    set(labels ${label})
    if(name MATCHES "concurren")
      set(labels ${label}_concurrency)
    endif()
    set(env "${GSH_TEST_ENV}")
    set(fixture "")
    if(GSH_SANITIZE STREQUAL "thread" AND name IN_LIST GSH_TSAN_GRPC_TESTS)
      set(env "TSAN_OPTIONS=${GSH_TSAN_OPTIONS}:history_size=7:halt_on_error=0:exitcode=0:log_path=${GSH_TSAN_LOG_DIR}/${name}")
      set(fixture FIXTURES_REQUIRED tsan_logs)
    endif()
    gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                         PROPERTIES LABELS "${labels}" TIMEOUT 600 ENVIRONMENT "${env}" ${fixture})
  endforeach()
endfunction()

# PCL: tests compare with it directly. gsh_training: the core tests make their codebooks and SVMs
# with the trainers (k-means and the SVM's training left core with issue 15) and test them there.
gsh_add_tests(core core gsh_core gsh_training gsh::pcl_core)
gsh_add_tests(io io gsh_io gsh::pcl_io)
gsh_add_tests(models models gsh_training gsh_io)
# The sampling tests reach the trainer's private sample maker (models/src/training_internal.h).
target_include_directories(training_test PRIVATE ${CMAKE_SOURCE_DIR}/models/src)
# The bundle tests edit payloads field by field.
target_link_libraries(bundle_test PRIVATE gsh_proto)
# The CLI tests run the real gsh-train and gsh-eval.
target_compile_definitions(cli_test PRIVATE GSH_TRAIN_BINARY="$<TARGET_FILE:gsh-train>"
                                            GSH_EVAL_BINARY="$<TARGET_FILE:gsh-eval>")
add_dependencies(cli_test gsh-train gsh-eval)
gsh_add_tests(data data gsh_io gsh_core gsh_training gsh::pcl_io)
gsh_add_tests(server server gsh_service gsh_training)  # training: the tests' small models

# The judge of the TSan logs, checked on a fixture log in every build: one race between two
# accesses of our code (an unannotated hand-over through gRPC), one inside gRPC.
add_test(NAME OwnRaces.FindsTheRaceOfOurCodeInAFixtureLog
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/tsan/own_races.py /src/gsh /src/gsh/build
                 ${CMAKE_CURRENT_SOURCE_DIR}/fixtures/tsan/two_reports.log)
set_tests_properties(OwnRaces.FindsTheRaceOfOurCodeInAFixtureLog PROPERTIES LABELS server
  PASS_REGULAR_EXPRESSION "IN OUR CODE: operator= /src/gsh/server/src/service.cpp:19.*2 ThreadSanitizer reports in 1 logs; 1 between accesses of our code")
if(GSH_SANITIZE STREQUAL "thread")
  add_test(NAME TsanLogs.Reset COMMAND sh -c "rm -rf '${GSH_TSAN_LOG_DIR}' && mkdir -p '${GSH_TSAN_LOG_DIR}'")
  set_tests_properties(TsanLogs.Reset PROPERTIES FIXTURES_SETUP tsan_logs LABELS server_concurrency)
  add_test(NAME TsanLogs.NoRaceBetweenAccessesOfOurCode
           COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/tsan/own_races.py ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                   ${GSH_TSAN_LOG_DIR})
  set_tests_properties(TsanLogs.NoRaceBetweenAccessesOfOurCode PROPERTIES FIXTURES_CLEANUP tsan_logs
                       LABELS server_concurrency)
endif()
add_subdirectory(bench)
# Forbidden includes and training code in the server or client fail this (issue 15).
if(TARGET gsh-server AND TARGET gsh-client)
  add_test(NAME Layering.IncludesAndBinaries
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:gsh-server> $<TARGET_FILE:gsh-client> $<TARGET_FILE:gsh-train>)
  set_tests_properties(Layering.IncludesAndBinaries PROPERTIES LABELS "models;server" TIMEOUT 60)
endif()

# The sharded-training Jobs (docker/k8s/training) checked and run locally as Kubernetes runs them.
add_test(NAME Manifests.TrainingJobsRunAsKubernetesRunsThem
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/k8s_training_test.py ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:gsh-train>)
set_tests_properties(Manifests.TrainingJobsRunAsKubernetesRunsThem PROPERTIES LABELS "models" TIMEOUT 300)

add_subdirectory(e2e)
