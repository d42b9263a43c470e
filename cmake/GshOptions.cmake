# Project-wide build options: warnings per target, sanitizer builds.

set(GSH_SANITIZE "" CACHE STRING "Sanitizer build: '' (none), 'address' (address+undefined) or 'thread'")
set_property(CACHE GSH_SANITIZE PROPERTY STRINGS "" address thread)

# Sanitizer builds keep line tables only (-g1, after the build type's -g): enough for a report's
# file:line, and it halves the objects (pipeline.cpp under ASan: 18 MB with -g, 8 MB with -g1), so
# that the three builds of a CI run fit a small disk.
if(NOT GSH_SANITIZE STREQUAL "")
  add_compile_options(-g1)
endif()

if(GSH_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Eigen switches to its own aligned allocator under ASan, while Debian's PCL libraries (built
  # without ASan) use plain malloc: memory allocated inside PCL and freed by inline destructors
  # in our code then corrupts the heap. Keep Eigen on plain malloc everywhere, as PCL has it.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
elseif(GSH_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
elseif(NOT GSH_SANITIZE STREQUAL "")
  message(FATAL_ERROR "GSH_SANITIZE must be '', 'address' or 'thread', not '${GSH_SANITIZE}'")
endif()

# Warnings on our own targets only (third-party headers come in as SYSTEM).
function(gsh_target_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                         -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast)
endfunction()
