include(GoogleTest)

# The test-support library: fakes, fixtures and scene builders shared by the suites (never linked
# into a product). Tests include its headers as "support/...".
file(GLOB support_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_library(pickcell_test_support STATIC ${support_sources})
target_include_directories(pickcell_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pickcell_test_support PUBLIC pickcell_sim pickcell_calibration pickcell_cell
  pickcell_camera GTest::gtest PRIVATE pickcell_warnings)

# One GoogleTest binary per folder, from its test_*.cpp files. A folder without tests is an error:
# a suite must never vanish silently.
# Extra gtest properties may follow the keyword PROPERTIES.
function(pickcell_test_module name dir)
  cmake_parse_arguments(PARSE_ARGV 2 arg "" "" "PROPERTIES")
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.cpp)
  if(NOT sources)
    message(FATAL_ERROR "tests/${dir} has no test_*.cpp")
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${arg_UNPARSED_ARGUMENTS} pickcell_test_support GTest::gtest
    GTest::gtest_main pickcell_warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    PICKCELL_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    PICKCELL_BINARY="$<TARGET_FILE:pickcell>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 ${arg_PROPERTIES})
endfunction()

pickcell_test_module(test_geometry geometry pickcell_geometry)
pickcell_test_module(test_io io pickcell_io)
pickcell_test_module(test_vision vision pickcell_vision pickcell_sim)
pickcell_test_module(test_sim sim pickcell_sim)
pickcell_test_module(test_calibration calibration pickcell_calibration pickcell_sim)
pickcell_test_module(test_cell cell pickcell_cell pickcell_sim)
pickcell_test_module(test_service service pickcell_service pickcell_sim PkgConfig::HTTPLIB)
pickcell_test_module(test_cli cli pickcell_cli pickcell_sim PkgConfig::HTTPLIB)
add_dependencies(test_service pickcell)
target_compile_definitions(test_cli PRIVATE PICKCELL_SYNTH_BINARY="$<TARGET_FILE:pickcell-synth>")
add_dependencies(test_cli pickcell pickcell-synth)

# Driver tests: the real Modbus/TCP server against real clients (libmodbus, pymodbus) on
# 127.0.0.1 with ephemeral ports; the test is the PLC, so it may call libmodbus itself.
pickcell_test_module(test_drivers drivers/modbus pickcell_modbus PkgConfig::MODBUS)
target_compile_definitions(test_drivers PRIVATE
  PICKCELL_PYMODBUS_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/drivers/modbus/pymodbus_client.py")
# Camera driver tests: real drivers against real inputs (image files, the renderer, Aravis' own
# simulated camera, a missing V4L2 node) and the reconnect logic with a fake clock.
# The GigE Vision simulator binds GVCP port 3956 on 127.0.0.1: one test process at a time.
pickcell_test_module(test_camera drivers/camera pickcell_camera
  PROPERTIES RESOURCE_LOCK pickcell_gvcp_3956)

if(PICKCELL_BUILD_BENCHMARKS)
  add_subdirectory(benchmark)
endif()
add_subdirectory(integration)
add_subdirectory(fuzz)

# The layout rules (README, "Development"): includes run one way; no file over 600 lines and no
# function over 80 lines in src/ and drivers/. The self-test shows the checker sees violations.
add_test(NAME layout.SelfTest COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_layout.py
  --self-test)
add_test(NAME layout.Rules COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_layout.py
  ${PROJECT_SOURCE_DIR})
