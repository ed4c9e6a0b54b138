include(GoogleTest)

# One GoogleTest binary per module folder, from its test_*.cpp files.
function(pickcell_test_module name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main pickcell_warnings)
  target_compile_definitions(${name} PRIVATE
    PICKCELL_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

add_subdirectory(tools)
pickcell_test_module(test_geometry geometry pickcell_geometry)
pickcell_test_module(test_vision vision pickcell_vision pickcell_synth)
pickcell_test_module(test_calibration calibration pickcell_calibration pickcell_synth)
pickcell_test_module(test_app app pickcell_app pickcell_synth)
if(TARGET test_app)
  # The app tests run the real binary as a subprocess.
  target_compile_definitions(test_app PRIVATE PICKCELL_BINARY="$<TARGET_FILE:pickcell>")
  add_dependencies(test_app pickcell)
endif()
if(TARGET pickcell_cell)
  pickcell_test_module(test_cell cell pickcell_cell pickcell_synth)
endif()
# Driver tests: the owner of drivers/ defines test targets in tests/drivers/CMakeLists.txt.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/drivers/CMakeLists.txt)
  add_subdirectory(drivers)
endif()
if(PICKCELL_BUILD_BENCHMARKS)
  add_subdirectory(benchmark)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/integration/CMakeLists.txt)
  add_subdirectory(integration)
endif()
