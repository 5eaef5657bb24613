# Tests by layer, each labelled for ctest -L:
#   unit  pure functions and modules          sim   model validation and calibration
#   hw    hardware backend on a fake sysfs    e2e   service and clients over DDS on loopback
foreach(layer unit sim hw e2e)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt)
    add_subdirectory(${layer})
  endif()
endforeach()
