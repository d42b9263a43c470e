# gsh_bench: Google Benchmark executable; every *_bench.cpp in this folder joins it.
find_package(benchmark REQUIRED)
file(GLOB GSH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
if(GSH_BENCH_SOURCES)
  add_executable(gsh_bench ${GSH_BENCH_SOURCES})
  target_include_directories(gsh_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(gsh_bench PRIVATE gsh_core gsh::pcl_core benchmark::benchmark benchmark::benchmark_main)
  gsh_target_warnings(gsh_bench)
endif()
