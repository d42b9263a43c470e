# gsh_io: reading clouds and meshes from files, beside the pipeline (which never touches files).

file(GLOB GSH_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gsh_io STATIC ${GSH_IO_SOURCES})
target_include_directories(gsh_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gsh_io PUBLIC gsh_core PRIVATE gsh::pcl_io)
set_target_properties(gsh_io PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_io)
