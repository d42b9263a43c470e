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
  set(GSH_TEST_ENV "TSAN_OPTIONS=second_deadlock_stack=1:halt_on_error=1:suppressions=${CMAKE_CURRENT_SOURCE_DIR}/tsan.supp")
endif()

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
    gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                         PROPERTIES LABELS "${labels}" TIMEOUT 600 ENVIRONMENT "${GSH_TEST_ENV}")
  endforeach()
endfunction()

gsh_add_tests(core core gsh_core gsh::pcl_core)  # PCL: tests compare with it directly
gsh_add_tests(io io gsh_io gsh::pcl_io)
gsh_add_tests(models models gsh_models gsh_io)
# The CLI tests run the real gsh-train and gsh-eval.
target_compile_definitions(cli_test PRIVATE GSH_TRAIN_BINARY="$<TARGET_FILE:gsh-train>"
                                            GSH_EVAL_BINARY="$<TARGET_FILE:gsh-eval>")
add_dependencies(cli_test gsh-train gsh-eval)
gsh_add_tests(data data gsh_io gsh_core gsh::pcl_io)
gsh_add_tests(server server gsh_service)
add_subdirectory(bench)
add_subdirectory(e2e)
