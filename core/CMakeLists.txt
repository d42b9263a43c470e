# gsh_core: the pure library (geometry types, pre-processing, pipeline stages).
# PCL is a private dependency: it never appears in a public header.
file(GLOB GSH_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gsh_core STATIC ${GSH_CORE_SOURCES})
target_include_directories(gsh_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# libsvm (Debian libsvm-dev) for the classifier: private, never in a public header.
find_library(GSH_LIBSVM svm REQUIRED)
find_path(GSH_LIBSVM_INCLUDE libsvm/svm.h REQUIRED)
target_link_libraries(gsh_core PUBLIC Eigen3::Eigen PRIVATE gsh::pcl_core ${GSH_LIBSVM})
target_include_directories(gsh_core SYSTEM PRIVATE ${GSH_LIBSVM_INCLUDE})
set_target_properties(gsh_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
gsh_target_warnings(gsh_core)

add_subdirectory(io)
