// Counts heap allocations in the test binary that links alloc_counter.cpp.
#pragma once
namespace gyrod::test {
long allocation_count();
}
