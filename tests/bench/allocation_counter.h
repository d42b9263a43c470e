#pragma once
// Heap allocations made by this process so far: allocation_counter.cpp interposes glibc's
// malloc, calloc, realloc and the aligned forms (operator new, Eigen, PCL and FLANN all end
// there), so that a benchmark can report allocations per call (the difference around it).
// Linked into the benchmark executables only. Under a sanitizer, which interposes malloc itself,
// nothing is counted and Counting() is false.

#include <cstdint>

namespace gsh::bench {

bool Counting();
std::uint64_t Allocations();

}  // namespace gsh::bench
