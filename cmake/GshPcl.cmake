# PCL without PCLConfig.cmake: Debian's config drags in all of VTK (whose targets then want
# MPI::MPI_C), though we use none of it. We only need PCL's headers and a few of its shared
# libraries, whose own dependencies the dynamic linker resolves.
find_path(GSH_PCL_INCLUDE_DIR pcl/point_types.h PATH_SUFFIXES pcl-1.14 pcl-1.13 pcl-1.12 REQUIRED)
find_path(GSH_FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)

function(gsh_pcl_target name)
  add_library(${name} INTERFACE IMPORTED GLOBAL)
  set(libs "")
  foreach(component ${ARGN})
    find_library(GSH_PCL_${component}_LIBRARY pcl_${component} REQUIRED)
    list(APPEND libs ${GSH_PCL_${component}_LIBRARY})
  endforeach()
  set_target_properties(${name} PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${GSH_PCL_INCLUDE_DIR};${GSH_FLANN_INCLUDE_DIR}"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${GSH_PCL_INCLUDE_DIR};${GSH_FLANN_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${libs};Eigen3::Eigen")
endfunction()

gsh_pcl_target(gsh::pcl_core common octree search kdtree sample_consensus features surface filters)
gsh_pcl_target(gsh::pcl_io common io)
