magcal_add_gtest(NAME geo_test
                 SOURCES vallado_test.cpp cached_test.cpp geodetic_test.cpp frames_test.cpp
                         no_alloc_test.cpp
                 LIBS magcal_geo magcal_test_counting_allocator LABELS unit)
