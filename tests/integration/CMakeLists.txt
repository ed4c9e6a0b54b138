# Integration tests: the real pickcelld process on loopback, driven like a PLC (libmodbus in the
# test, pymodbus, the simulated PLC tool), plus the systemd unit and notify protocol.
file(GLOB integration_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_integration ${integration_sources})
target_include_directories(test_integration PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
# The test is the PLC: it may use libmodbus directly (the product keeps it in drivers/).
target_link_libraries(test_integration PRIVATE pickcell_service pickcell_test_support PkgConfig::MODBUS GTest::gtest
  GTest::gtest_main pickcell_warnings)
target_compile_definitions(test_integration PRIVATE
  PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PICKCELLD_BINARY="$<TARGET_FILE:pickcelld>"
  PICKCELL_SIM_PLC_BINARY="$<TARGET_FILE:pickcell-sim-plc>"
  PICKCELL_TOOL_BINARY="$<TARGET_FILE:pickcell>"
  PICKCELL_CAMERA_PROBE_BINARY="$<TARGET_FILE:pickcell-camera-probe>"
  PICKCELL_SYNTH_BINARY="$<TARGET_FILE:pickcell-synth>"
  PICKCELL_PROJECT_VERSION="${PROJECT_VERSION}"
  PICKCELL_PYMODBUS_PLC="${CMAKE_CURRENT_SOURCE_DIR}/pymodbus_plc.py"
  PICKCELL_CONFIGURED_UNIT="${CMAKE_BINARY_DIR}/systemd/pickcelld.service"
  PICKCELL_INSTALLED_BINARY="${CMAKE_INSTALL_FULL_BINDIR}/pickcelld")
add_dependencies(test_integration pickcelld pickcell-sim-plc pickcell pickcell-camera-probe
  pickcell-synth)
gtest_discover_tests(test_integration DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120
  LABELS integration)
add_test(NAME integration.InstallLayout
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-check -DSYSTEMD_DIR=${PICKCELL_SYSTEMD_DIR}
    -DUDEV_DIR=${PICKCELL_UDEV_DIR}
    -DMAN_PAGES=$<AND:$<BOOL:${PICKCELL_MAN_PAGES}>,$<BOOL:${PICKCELL_HELP2MAN}>>
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_install.cmake)
set_tests_properties(integration.InstallLayout PROPERTIES TIMEOUT 120 LABELS integration)
