# Hardware edges (cameras, Modbus server); each behind a small interface with a fake.

# Modbus/TCP server for the PLC. Every libmodbus call of the project lives in this library.
add_library(pickcell_modbus STATIC modbus/modbus_server.cpp)
target_include_directories(pickcell_modbus PUBLIC ${PROJECT_SOURCE_DIR}/drivers
  ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pickcell_modbus PUBLIC pickcell_cell Threads::Threads
  PRIVATE PkgConfig::MODBUS pickcell_warnings)
add_subdirectory(camera)

# pickcell-sim-plc: a simulated PLC (a Modbus client) for the simulated cell and commissioning.
add_executable(pickcell-sim-plc modbus/sim_plc_main.cpp)
target_link_libraries(pickcell-sim-plc PRIVATE pickcell_app PkgConfig::MODBUS pickcell_warnings)
install(TARGETS pickcell-sim-plc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
