# End-to-end tests (label e2e): ecavd on the simulated valve and the clients over DDS on loopback.
add_executable(rawcmd rawcmd.c)
ecav_target_defaults(rawcmd)
target_link_libraries(rawcmd PRIVATE ecav_idl)

# Each test gets its own DDS domain so ctest -j never lets two tests' participants meet.
set(ECAV_E2E_DOMAIN 100)
function(ecav_e2e name)
  math(EXPR ECAV_E2E_DOMAIN "${ECAV_E2E_DOMAIN} + 1")
  set(ECAV_E2E_DOMAIN ${ECAV_E2E_DOMAIN} PARENT_SCOPE)
  ecav_add_test(NAME e2e_${name} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e_${name}.sh LABELS e2e TIMEOUT 120)
  set_tests_properties(e2e_${name} PROPERTIES ENVIRONMENT
    "ECAVD=$<TARGET_FILE:ecavd>;ECAVCTL=$<TARGET_FILE:ecavctl>;ECAVMON=$<TARGET_FILE:ecavmon>;ECAVEXP=$<TARGET_FILE:ecavexp>;ECAV_RAWCMD=$<TARGET_FILE:rawcmd>;ECAV_SRC=${PROJECT_SOURCE_DIR};ECAV_DOMAIN=${ECAV_E2E_DOMAIN}")
endfunction()

ecav_e2e(onoff)
ecav_e2e(validation)
ecav_e2e(expiry)
ecav_e2e(config)
ecav_e2e(hw)
ecav_e2e(multivalve)
ecav_e2e(faults)
ecav_e2e(experiment)
