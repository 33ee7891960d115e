# Test support shared by every test folder.
# Counting allocator: replaces global operator new/delete in the test executable that links it,
# so a test can prove a code path allocates nothing (counting is on only inside an
# magcal::test::AllocationScope):
#   magcal_add_gtest(NAME ... LIBS magcal_test_counting_allocator ...)
add_library(magcal_test_counting_allocator OBJECT counting_allocator.cpp)
target_include_directories(magcal_test_counting_allocator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
magcal_warnings(magcal_test_counting_allocator)
# Header-only fixtures (temp_dir.hpp, state_fixtures.hpp, correlated_mc_scenario.hpp): the
# include path only.
#   magcal_add_gtest(NAME ... LIBS magcal_test_support ...)
add_library(magcal_test_support INTERFACE)
target_include_directories(magcal_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
