# pickcell-sim-plc: the simulated PLC (README: "Running the service"). Included from
# drivers/CMakeLists.txt; it is a Modbus client, so it lives with the project's other libmodbus code.
add_executable(pickcell-sim-plc ${CMAKE_CURRENT_LIST_DIR}/sim_plc_main.cpp)
target_link_libraries(pickcell-sim-plc PRIVATE pickcell_app PkgConfig::MODBUS pickcell_warnings)
install(TARGETS pickcell-sim-plc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
