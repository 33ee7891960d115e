# A ground simulator as a user would write it: magcal found as an installed CMake package only
# (no path into magcal's source or build tree).
cmake_minimum_required(VERSION 3.25)
project(magcal_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(magcal 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE magcal::field)
# Reported by the test so the log shows which package was used.
message(STATUS "consumer: magcal ${magcal_VERSION} from ${magcal_DIR}, data ${magcal_DATA_DIR}")
