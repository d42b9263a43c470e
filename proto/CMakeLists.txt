# gsh_proto: the service definition, compiled once and linked by server and client.
find_package(Protobuf REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GRPCPP REQUIRED IMPORTED_TARGET grpc++)
find_program(GSH_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(src ${CMAKE_CURRENT_SOURCE_DIR})
set(out ${CMAKE_CURRENT_BINARY_DIR})
# grpc.health.v1 too (from Debian's grpc-proto, which has no compiled copy): the client's stub,
# and the descriptor the server needs because gRPC's default health service is not built on
# protobuf: without it server reflection lists grpc.health.v1.Health but cannot describe it, and
# grpcurl or buf cannot call it.
set(grpc_protos /usr/share/grpc-proto)
if(NOT EXISTS ${grpc_protos}/grpc/health/v1/health.proto)
  message(FATAL_ERROR "grpc/health/v1/health.proto not found under ${grpc_protos} (Debian package grpc-proto)")
endif()
set(generated ${out}/gsh/v1/gsh.pb.cc ${out}/gsh/v1/gsh.pb.h ${out}/gsh/v1/gsh.grpc.pb.cc ${out}/gsh/v1/gsh.grpc.pb.h
              ${out}/gsh/v1/bundle.pb.cc ${out}/gsh/v1/bundle.pb.h
              ${out}/grpc/health/v1/health.pb.cc ${out}/grpc/health/v1/health.pb.h
              ${out}/grpc/health/v1/health.grpc.pb.cc ${out}/grpc/health/v1/health.grpc.pb.h)
add_custom_command(
  OUTPUT ${generated}
  COMMAND protobuf::protoc --proto_path=${src} --cpp_out=${out} --grpc_out=${out}
          --plugin=protoc-gen-grpc=${GSH_GRPC_CPP_PLUGIN} ${src}/gsh/v1/gsh.proto
  COMMAND protobuf::protoc --proto_path=${src} --cpp_out=${out} ${src}/gsh/v1/bundle.proto
  COMMAND protobuf::protoc --proto_path=${grpc_protos} --cpp_out=${out} --grpc_out=${out}
          --plugin=protoc-gen-grpc=${GSH_GRPC_CPP_PLUGIN} ${grpc_protos}/grpc/health/v1/health.proto
  DEPENDS ${src}/gsh/v1/gsh.proto ${src}/gsh/v1/bundle.proto ${grpc_protos}/grpc/health/v1/health.proto
  COMMENT "protoc gsh/v1/gsh.proto gsh/v1/bundle.proto grpc/health/v1/health.proto")

add_library(gsh_proto STATIC ${generated})
target_include_directories(gsh_proto SYSTEM PUBLIC ${out})
target_link_libraries(gsh_proto PUBLIC protobuf::libprotobuf PkgConfig::GRPCPP)
set_target_properties(gsh_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

# gsh_rpc: conversions between core types and gsh.v1 messages, and the error -> status mapping.
add_library(gsh_rpc STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/rpc.cpp)
target_include_directories(gsh_rpc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gsh_rpc PUBLIC gsh_proto gsh_core)
set_target_properties(gsh_rpc PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_rpc)
