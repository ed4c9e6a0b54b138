file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER app_sources EXCLUDE REGEX ".*_main\\.cpp$")
# ViSP 3.5's headers do not parse as C++20; the file that includes them is C++17 (see src/).
file(GLOB app_visp_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_visp.cpp)
set_source_files_properties(${app_visp_sources} PROPERTIES COMPILE_OPTIONS "-std=c++17")
add_library(pickcell_app STATIC ${app_sources})
target_include_directories(pickcell_app PUBLIC ${PROJECT_SOURCE_DIR}/src)
# The daemon's pieces (daemon_config, cell_service, notify, logging) live here too; they pull in
# the cell, the camera drivers, the Modbus server and libsystemd.
target_link_libraries(pickcell_app PUBLIC pickcell_calibration pickcell_cell pickcell_camera
  pickcell_modbus PkgConfig::SYSTEMD yaml-cpp Threads::Threads
  PRIVATE pickcell_warnings)

add_executable(pickcell pickcell_main.cpp)
target_link_libraries(pickcell PRIVATE pickcell_app pickcell_warnings)
install(TARGETS pickcell RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The cell service (README: "Running the service") and its systemd unit and example configuration.
add_executable(pickcelld pickcelld_main.cpp)
target_link_libraries(pickcelld PRIVATE pickcell_app pickcell_warnings)
target_compile_definitions(pickcelld PRIVATE PICKCELL_VERSION="${PROJECT_VERSION}")
install(TARGETS pickcelld RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The unit names the installed binary and docs; for a prefix other than /usr they are rewritten.
# The configuration stays /etc/pickcell/pickcelld.yaml whatever the prefix (ConfigurationDirectory).
set(PICKCELLD_BINARY ${CMAKE_INSTALL_FULL_BINDIR}/pickcelld)
file(READ ${PROJECT_SOURCE_DIR}/systemd/pickcelld.service pickcelld_unit)
string(REPLACE "/usr/bin/pickcelld" "${PICKCELLD_BINARY}" pickcelld_unit "${pickcelld_unit}")
string(REPLACE "/usr/share/doc/pickcell" "${CMAKE_INSTALL_FULL_DOCDIR}" pickcelld_unit
  "${pickcelld_unit}")
file(WRITE ${CMAKE_BINARY_DIR}/systemd/pickcelld.service "${pickcelld_unit}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/systemd/pickcelld.service)
install(FILES ${CMAKE_BINARY_DIR}/systemd/pickcelld.service
  DESTINATION ${CMAKE_INSTALL_PREFIX}/lib/systemd/system)
# Examples only: cmake --install must never overwrite a cell's /etc/pickcell/pickcelld.yaml.
file(GLOB pickcelld_configs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/*.yaml)
install(FILES ${pickcelld_configs} DESTINATION ${CMAKE_INSTALL_DATADIR}/pickcell/config)
if(EXISTS ${PROJECT_SOURCE_DIR}/README.md)
  install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
endif()
