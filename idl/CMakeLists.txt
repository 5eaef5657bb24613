# ecav_idl: the generated DDS types of ecav.idl plus the topic names and QoS every program must use.
idlc_generate(TARGET ecav_idl_gen FILES ecav.idl WARNINGS no-implicit-extensibility)

add_library(ecav_idl STATIC topics.c)
ecav_target_defaults(ecav_idl)
target_link_libraries(ecav_idl PUBLIC $<BUILD_INTERFACE:ecav_idl_gen> CycloneDDS::ddsc)
target_include_directories(ecav_idl PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
set_target_properties(ecav_idl PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(ecav::idl ALIAS ecav_idl)

install(FILES ecav.idl DESTINATION ${CMAKE_INSTALL_DATADIR}/ecav/idl)
