# idl/magcal.idl and idl/ros2/*.idl -> target magcal_idl (added by the DDS module when present).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/idl.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/idl.cmake)
endif()
