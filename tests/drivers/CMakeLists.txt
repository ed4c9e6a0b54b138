# Driver tests: the real Modbus/TCP server thread against real clients (libmodbus, pymodbus) on
# 127.0.0.1 with ephemeral ports.
file(GLOB driver_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(driver_test_sources AND TARGET pickcell_modbus)
  add_executable(test_drivers ${driver_test_sources})
  target_link_libraries(test_drivers PRIVATE pickcell_modbus PkgConfig::MODBUS GTest::gtest
    GTest::gtest_main pickcell_warnings)
  target_compile_definitions(test_drivers PRIVATE
    PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    PICKCELL_PYMODBUS_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/pymodbus_client.py")
  gtest_discover_tests(test_drivers DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endif()

# Camera driver tests keep their own folder and target.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/camera/CMakeLists.txt AND TARGET pickcell_camera)
  add_subdirectory(camera)
endif()
