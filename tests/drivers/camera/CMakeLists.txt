# Camera driver tests: real drivers against real inputs (image files, the renderer, Aravis' own
# simulated cameras, a missing V4L2 node) and the reconnect logic with a fake clock.
file(GLOB camera_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_camera ${camera_test_sources})
target_link_libraries(test_camera PRIVATE pickcell_camera GTest::gtest GTest::gtest_main
  pickcell_warnings)
target_compile_definitions(test_camera PRIVATE
  PICKCELL_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The GigE Vision simulator binds GVCP port 3956 on 127.0.0.1: one test process at a time.
gtest_discover_tests(test_camera DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 120 RESOURCE_LOCK pickcell_gvcp_3956)
