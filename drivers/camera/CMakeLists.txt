# Camera drivers of pickcelld: the Camera interface, its drivers (file, sim, gige via Aravis 0.8,
# v4l2 via ViSP) and the fakes. All camera SDK calls live in this directory.
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
find_package(VISP 3.5 REQUIRED COMPONENTS visp_sensor)
# VISPConfig.cmake resets the standard; ours is C++20.
set(CMAKE_CXX_STANDARD 20)

file(GLOB camera_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pickcell_camera STATIC ${camera_sources})
target_include_directories(pickcell_camera PUBLIC ${PROJECT_SOURCE_DIR}/drivers
  ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pickcell_camera
  PUBLIC pickcell_vision pickcell_sim pickcell_io ${OpenCV_LIBS}
  PRIVATE PkgConfig::ARAVIS visp_sensor pickcell_warnings)
# ViSP 3.5's headers do not parse as C++20, so the file that includes them is C++17.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/v4l2_camera_visp.cpp
  PROPERTIES COMPILE_OPTIONS "-std=c++17")
