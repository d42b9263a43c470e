# gsh_models: the model bundle (read and written here only), the data-set scan and training;
# the trainer and evaluator executables (src/*_main.cpp) build on it.
file(GLOB GSH_MODELS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER GSH_MODELS_SOURCES EXCLUDE REGEX "_main\\.cpp$")
add_library(gsh_models STATIC ${GSH_MODELS_SOURCES})
target_include_directories(gsh_models PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gsh_models PUBLIC gsh_core gsh_io PRIVATE gsh_proto)
target_compile_definitions(gsh_models PRIVATE GSH_VERSION="${PROJECT_VERSION}")
set_target_properties(gsh_models PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_models)

find_package(CLI11 CONFIG REQUIRED)
add_executable(gsh-train src/train_main.cpp)
target_link_libraries(gsh-train PRIVATE gsh_models gsh_io gsh::pcl_core CLI11::CLI11)
set_target_properties(gsh-train PROPERTIES OUTPUT_NAME gsh-train)
gsh_target_warnings(gsh-train)

add_executable(gsh-eval src/eval_main.cpp)
target_link_libraries(gsh-eval PRIVATE gsh_models gsh_io gsh::pcl_core CLI11::CLI11)
set_target_properties(gsh-eval PROPERTIES OUTPUT_NAME gsh-eval)
gsh_target_warnings(gsh-eval)
