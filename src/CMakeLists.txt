# The core, free of hardware. Each folder is one static library; sources are globbed per folder so
# that adding a file needs no edit here. The folders build on each other in one direction only
# (README, "Development"): geometry, io < vision, sim < calibration, cell < (drivers) < service, cli
# < app. tests/layout checks that no include runs the other way.
function(pickcell_module name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE pickcell_warnings)
  # ViSP 3.5's headers do not parse as C++20 (template-id constructors, CWG 2237), so the few
  # files that include them are named *_visp.cpp and compiled as C++17 (the later -std flag wins).
  file(GLOB visp_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_visp.cpp)
  set_source_files_properties(${visp_sources} PROPERTIES COMPILE_OPTIONS "-std=c++17")
endfunction()

pickcell_module(pickcell_geometry geometry)
target_link_libraries(pickcell_geometry PUBLIC Eigen3::Eigen)

pickcell_module(pickcell_io io)
target_link_libraries(pickcell_io PUBLIC pickcell_geometry yaml-cpp nlohmann_json::nlohmann_json)

pickcell_module(pickcell_vision vision)
target_link_libraries(pickcell_vision PUBLIC pickcell_geometry pickcell_io ${OpenCV_LIBS}
  visp_core visp_vision visp_detection Ceres::ceres yaml-cpp PRIVATE ZLIB::ZLIB)

# The simulator: the renderer and the synthetic cell (ground truth for tests and benchmarks).
pickcell_module(pickcell_sim sim)
target_link_libraries(pickcell_sim PUBLIC pickcell_vision pickcell_io ${OpenCV_LIBS}
  Ceres::ceres Threads::Threads)

pickcell_module(pickcell_calibration calibration)
target_link_libraries(pickcell_calibration PUBLIC pickcell_vision pickcell_io Ceres::ceres
  yaml-cpp Threads::Threads)
# The calibration file records the pickcell that computed it (calibration::pickcellVersion).
target_compile_definitions(pickcell_calibration PRIVATE PICKCELL_VERSION="${PROJECT_VERSION}")

# The pick cycle, the register map and the cell's state machines; drivers and the daemon build on it.
pickcell_module(pickcell_cell cell)
target_link_libraries(pickcell_cell PUBLIC pickcell_vision pickcell_calibration Threads::Threads)

# The daemon's wiring: configuration, the cell service, sd_notify, logging.
pickcell_module(pickcell_service service)
target_link_libraries(pickcell_service PUBLIC pickcell_calibration pickcell_cell pickcell_camera
  pickcell_modbus PkgConfig::SYSTEMD yaml-cpp Threads::Threads PRIVATE PkgConfig::HTTPLIB)

# The offline pickcell command line: it opens no camera and serves no Modbus (`pickcell status` is
# an HTTP client of pickcelld's status page). `pickcell replay` and `pickcell records` read
# pickcelld's configuration and records with the daemon's own code, hence the service library.
pickcell_module(pickcell_cli cli)
target_link_libraries(pickcell_cli PUBLIC pickcell_calibration pickcell_cell pickcell_vision
  pickcell_io yaml-cpp PRIVATE pickcell_service PkgConfig::HTTPLIB)

add_subdirectory(app)
