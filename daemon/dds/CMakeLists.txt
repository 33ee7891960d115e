# magcal_dds: RAII over the Cyclone DDS C API, topic table and QoS profiles (daemon/dds/README.md).
add_library(magcal_dds STATIC
  entity.cpp participant.cpp topics.cpp writer.cpp reader.cpp waitset.cpp names.cpp ros2.cpp)
target_include_directories(magcal_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(magcal_dds PUBLIC magcal_core magcal_idl CycloneDDS::ddsc)
magcal_warnings(magcal_dds)
