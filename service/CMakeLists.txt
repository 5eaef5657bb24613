# ecav_core: controller, config parsing, validation, queues, metrics, the state file (JSON). No DDS: the
# offline simulator, the backends and the tests link it, so a limit or a metric is defined once.
add_library(ecav_core STATIC
  types.c
  config.c
  spsc.c
  controller.c
  metrics.c
  experiment.c
  state.c
)
ecav_target_defaults(ecav_core)
target_include_directories(ecav_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(ecav_core PUBLIC PkgConfig::INIH PkgConfig::JANSSON m)
set_target_properties(ecav_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(ecav::core ALIAS ecav_core)

# ecav_service: the threads, DDS and the backends meet here.
add_library(ecav_service STATIC service.c experiment_idl.c)
ecav_target_defaults(ecav_service)
target_link_libraries(ecav_service PUBLIC ecav_core ecav_idl ecav_sim ecav_hw CycloneDDS::ddsc Threads::Threads
                                           PkgConfig::SYSTEMD)

add_executable(ecavd ecavd.c)
ecav_target_defaults(ecavd)
target_compile_definitions(ecavd PRIVATE ECAV_VERSION="${PROJECT_VERSION}")
target_link_libraries(ecavd PRIVATE ecav_service)
install(TARGETS ecavd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
