# Deployment files: example configs and Cyclone DDS profiles, installed under share/ecav.
install(FILES ecavd.ini cyclonedds-loopback.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/ecav)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/ecavd-hw.example.ini)
  install(FILES ecavd-hw.example.ini DESTINATION ${CMAKE_INSTALL_DATADIR}/ecav)
endif()
install(DIRECTORY experiments/ DESTINATION ${CMAKE_INSTALL_DATADIR}/ecav/experiments
        FILES_MATCHING PATTERN "*.ini" PATTERN "README.md")
