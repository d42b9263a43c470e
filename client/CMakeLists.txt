# gsh-client: the command-line client of gsh.v1.Classifier. Its logic lives in gsh_client (free
# functions: channel set-up, file -> request, statistics, output), which the e2e tests and the
# service benchmark link too; main.cpp only wires CLI11 to it.
find_package(CLI11 CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_path(GSH_GRPC_PROTO_DIR grpc/health/v1/health.proto PATHS /usr/share/grpc-proto REQUIRED)

# grpc.health.v1 stubs: Debian ships the .proto but no compiled client for it.
set(health_out ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(health_generated ${health_out}/grpc/health/v1/health.pb.cc ${health_out}/grpc/health/v1/health.pb.h
                     ${health_out}/grpc/health/v1/health.grpc.pb.cc ${health_out}/grpc/health/v1/health.grpc.pb.h)
add_custom_command(
  OUTPUT ${health_generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${health_out}
  COMMAND protobuf::protoc --proto_path=${GSH_GRPC_PROTO_DIR} --cpp_out=${health_out} --grpc_out=${health_out}
          --plugin=protoc-gen-grpc=${GSH_GRPC_CPP_PLUGIN} ${GSH_GRPC_PROTO_DIR}/grpc/health/v1/health.proto
  DEPENDS ${GSH_GRPC_PROTO_DIR}/grpc/health/v1/health.proto
  COMMENT "protoc grpc/health/v1/health.proto")
add_library(gsh_client_health_proto STATIC ${health_generated})
target_include_directories(gsh_client_health_proto SYSTEM PUBLIC ${health_out})
target_link_libraries(gsh_client_health_proto PUBLIC gsh_proto)
set_target_properties(gsh_client_health_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

file(GLOB GSH_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER GSH_CLIENT_SOURCES EXCLUDE REGEX "main\\.cpp$")
add_library(gsh_client STATIC ${GSH_CLIENT_SOURCES})
target_include_directories(gsh_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gsh_client PUBLIC gsh_rpc gsh_io gsh_client_health_proto PRIVATE gsh_models)
gsh_target_warnings(gsh_client)

add_executable(gsh-client src/main.cpp)
target_link_libraries(gsh-client PRIVATE gsh_client CLI11::CLI11)
gsh_target_warnings(gsh-client)
