# One small main per program; all the work is in the libraries below.
function(pickcell_program name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} pickcell_warnings)
  target_compile_definitions(${name} PRIVATE PICKCELL_VERSION="${PROJECT_VERSION}")
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

pickcell_program(pickcell pickcell_main.cpp pickcell_cli)
pickcell_program(pickcelld pickcelld_main.cpp pickcell_service)
# A simulated PLC (a Modbus client) for the simulated cell; it plays the robot program.
pickcell_program(pickcell-sim-plc sim_plc_main.cpp pickcell_service)
# Commissioning tool: grabs from the configured camera and prints status and timing per frame.
pickcell_program(pickcell-camera-probe camera_probe_main.cpp pickcell_camera)
# The command-line generator of synthetic datasets (README: "Synthetic cell").
pickcell_program(pickcell-synth synth_main.cpp pickcell_sim)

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
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
