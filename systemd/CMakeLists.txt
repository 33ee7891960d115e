if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/install.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/install.cmake)
endif()
