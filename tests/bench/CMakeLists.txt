# gsh_bench: Google Benchmark executable; every *_bench.cpp in this folder joins it, except the
# service and hostile-input benches, which need gRPC, the model and a server binary and so get
# their own executables.
find_package(benchmark REQUIRED)
file(GLOB GSH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
list(FILTER GSH_BENCH_SOURCES EXCLUDE REGEX "/(service|hostile)_bench\\.cpp$")
if(GSH_BENCH_SOURCES)
  add_executable(gsh_bench ${GSH_BENCH_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/allocation_counter.cpp)
  target_include_directories(gsh_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(gsh_bench PRIVATE gsh_core gsh_training gsh::pcl_core benchmark::benchmark benchmark::benchmark_main)
  gsh_target_warnings(gsh_bench)
endif()

# gsh_service_bench: in-process classification vs loopback gRPC to a gsh-server it starts, and
# throughput with 1 vs 2 server workers. Needs the server target.
if(TARGET gsh-server AND TARGET gsh_client)
  add_executable(gsh_service_bench ${CMAKE_CURRENT_SOURCE_DIR}/service_bench.cpp
                                   ${CMAKE_CURRENT_SOURCE_DIR}/allocation_counter.cpp)
  target_include_directories(gsh_service_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(gsh_service_bench PRIVATE gsh_client gsh_runtime gsh_io benchmark::benchmark)
  target_compile_definitions(gsh_service_bench PRIVATE
    GSH_SERVER_BINARY="$<TARGET_FILE:gsh-server>"
    GSH_DEFAULT_MODEL="${PROJECT_SOURCE_DIR}/models/default.gshm"
    GSH_SHARED_DATA_DIR="${GSH_SHARED_DATA_DIR}")
  add_dependencies(gsh_service_bench gsh-server)
  gsh_target_warnings(gsh_service_bench)
endif()

# gsh_hostile_bench: how fast each row of the hostile-input table is answered (goal: 100 ms).
if(TARGET gsh-server AND TARGET gsh_client)
  add_executable(gsh_hostile_bench ${CMAKE_CURRENT_SOURCE_DIR}/hostile_bench.cpp)
  target_include_directories(gsh_hostile_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(gsh_hostile_bench PRIVATE gsh_client benchmark::benchmark)
  target_compile_definitions(gsh_hostile_bench PRIVATE
    GSH_SERVER_BINARY="$<TARGET_FILE:gsh-server>"
    GSH_DEFAULT_MODEL="${PROJECT_SOURCE_DIR}/models/default.gshm")
  add_dependencies(gsh_hostile_bench gsh-server)
  gsh_target_warnings(gsh_hostile_bench)
endif()
