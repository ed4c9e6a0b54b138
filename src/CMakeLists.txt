# The core, free of hardware. Each module is a static library; sources are globbed per module so
# that adding a file needs no edit here.
function(pickcell_module name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  list(FILTER sources EXCLUDE REGEX ".*_main\\.cpp$")
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE pickcell_warnings)
endfunction()

pickcell_module(pickcell_geometry geometry)
target_link_libraries(pickcell_geometry PUBLIC Eigen3::Eigen)

pickcell_module(pickcell_vision vision)
target_link_libraries(pickcell_vision PUBLIC pickcell_geometry ${OpenCV_LIBS} visp_core visp_vision
  visp_detection Ceres::ceres yaml-cpp)
# ViSP 3.5's headers do not parse as C++20 (template-id constructors, CWG 2237), so the few files
# that include them are named *_visp.cpp and compiled as C++17 (the later -std flag wins).
file(GLOB vision_visp_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vision/*_visp.cpp)
set_source_files_properties(${vision_visp_sources} PROPERTIES COMPILE_OPTIONS "-std=c++17")

pickcell_module(pickcell_calibration calibration)
target_link_libraries(pickcell_calibration PUBLIC pickcell_vision Ceres::ceres yaml-cpp
  Threads::Threads)

add_subdirectory(app)

# The pick cycle and the register map; the drivers and the daemon build on it.
file(GLOB cell_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cell/*.cpp)
if(cell_sources)
  pickcell_module(pickcell_cell cell)
  target_link_libraries(pickcell_cell PUBLIC pickcell_vision pickcell_calibration Threads::Threads)
endif()
