# gsh_models: the model bundle (read and written here only) and classification with a bundle;
# the trainer and evaluator executables build on it.
file(GLOB GSH_MODELS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gsh_models STATIC ${GSH_MODELS_SOURCES})
target_include_directories(gsh_models PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gsh_models PUBLIC gsh_core PRIVATE gsh_proto)
set_target_properties(gsh_models PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_models)
