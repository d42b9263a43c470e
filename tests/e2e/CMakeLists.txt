# End-to-end tests (label e2e): the real gsh-server binary on models/default.gshm over loopback,
# driven by the real gsh-client binary, by C++ stubs, and by an independent Python grpcio client.
# Also client_lib_test (label client): gsh_client's own logic, no server needed.
# The e2e tests are registered only once both binaries exist as targets.
if(TARGET gsh_client)
  add_executable(client_lib_test ${CMAKE_CURRENT_SOURCE_DIR}/client_lib_test.cpp)
  target_link_libraries(client_lib_test PRIVATE gsh_client gsh_test_support GTest::gtest GTest::gtest_main)
  gsh_target_warnings(client_lib_test)
  gtest_discover_tests(client_lib_test DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS client TIMEOUT 600 ENVIRONMENT "${GSH_TEST_ENV}")
endif()

if(NOT TARGET gsh-server OR NOT TARGET gsh-client)
  message(STATUS "e2e: gsh-server or gsh-client is not a target yet; e2e tests not registered")
  return()
endif()

set(GSH_E2E_MODEL ${PROJECT_SOURCE_DIR}/models/default.gshm)
# Debian's own python3 (the one python3-grpcio is installed for), not whatever python3 is first
# on PATH. The C++ tests use it to parse JSON output; the Python client test needs its grpc.
find_program(GSH_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
execute_process(COMMAND ${GSH_SYSTEM_PYTHON} -c "import grpc, google.protobuf"
                RESULT_VARIABLE python_grpc_missing OUTPUT_QUIET ERROR_QUIET)

# One executable per *_e2e_test.cpp; each test process starts its own server.
file(GLOB GSH_E2E_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_e2e_test.cpp)
foreach(src ${GSH_E2E_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE gsh_client gsh_test_support GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    GSH_SERVER_BINARY="$<TARGET_FILE:gsh-server>"
    GSH_CLIENT_BINARY="$<TARGET_FILE:gsh-client>"
    GSH_DEFAULT_MODEL="${GSH_E2E_MODEL}"
    GSH_PYTHON="${GSH_SYSTEM_PYTHON}")
  add_dependencies(${name} gsh-server gsh-client)
  gsh_target_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS e2e TIMEOUT 1800 ENVIRONMENT "${GSH_TEST_ENV}")
endforeach()

# The Python client: Debian's python3-grpcio has no grpc_health / grpc_reflection modules, so the
# health and reflection stubs are generated here too. They are generated flat (health_pb2.py, not
# grpc/health/v1/...): a generated "grpc" folder would shadow the grpc package itself.
find_program(GSH_GRPC_PYTHON_PLUGIN grpc_python_plugin)
set(python_out ${CMAKE_CURRENT_BINARY_DIR}/python)
set(grpc_protos /usr/share/grpc-proto/grpc)
if(NOT python_grpc_missing AND GSH_GRPC_PYTHON_PLUGIN AND EXISTS ${grpc_protos}/health/v1/health.proto
   AND EXISTS ${grpc_protos}/reflection/v1alpha/reflection.proto)
  find_package(Protobuf REQUIRED)
  set(python_stubs ${python_out}/gsh/v1/gsh_pb2.py ${python_out}/gsh/v1/gsh_pb2_grpc.py
                   ${python_out}/health_pb2.py ${python_out}/health_pb2_grpc.py
                   ${python_out}/reflection_pb2.py ${python_out}/reflection_pb2_grpc.py)
  set(python_protoc protobuf::protoc --python_out=${python_out} --grpc_python_out=${python_out}
                    --plugin=protoc-gen-grpc_python=${GSH_GRPC_PYTHON_PLUGIN})
  add_custom_command(
    OUTPUT ${python_stubs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${python_out}
    COMMAND ${python_protoc} --proto_path=${PROJECT_SOURCE_DIR}/proto ${PROJECT_SOURCE_DIR}/proto/gsh/v1/gsh.proto
    COMMAND ${python_protoc} --proto_path=${grpc_protos}/health/v1 ${grpc_protos}/health/v1/health.proto
    COMMAND ${python_protoc} --proto_path=${grpc_protos}/reflection/v1alpha
            ${grpc_protos}/reflection/v1alpha/reflection.proto
    DEPENDS ${PROJECT_SOURCE_DIR}/proto/gsh/v1/gsh.proto ${grpc_protos}/health/v1/health.proto
            ${grpc_protos}/reflection/v1alpha/reflection.proto
    COMMENT "protoc --python_out: gsh.proto, health.proto, reflection.proto")
  add_custom_target(gsh_e2e_python_stubs ALL DEPENDS ${python_stubs})
  add_test(NAME e2e_python_client
           COMMAND ${GSH_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
                   --server $<TARGET_FILE:gsh-server> --model ${GSH_E2E_MODEL} --stubs ${python_out})
  set_tests_properties(e2e_python_client PROPERTIES LABELS e2e TIMEOUT 1800 ENVIRONMENT "${GSH_TEST_ENV}")
else()
  message(STATUS "e2e: no /usr/bin/python3 with grpc, grpc_python_plugin or grpc protos; Python e2e test not registered")
endif()

# buf curl (@bufbuild/buf from npm, installed by scripts/setup.sh): a foreign client that works
# through server reflection alone.
find_program(GSH_BUF buf)
if(GSH_BUF)
  add_test(NAME e2e_buf_reflection
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/buf_reflection_test.sh $<TARGET_FILE:gsh-server> ${GSH_E2E_MODEL}
                   ${GSH_BUF})
  set_tests_properties(e2e_buf_reflection PROPERTIES LABELS e2e TIMEOUT 900 ENVIRONMENT "${GSH_TEST_ENV}")
else()
  message(STATUS "e2e: no buf on PATH (npm install -g @bufbuild/buf); buf reflection test not registered")
endif()
