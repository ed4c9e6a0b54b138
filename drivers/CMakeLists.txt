# Hardware edges (cameras, Modbus server); each behind a small interface with a fake. Libraries
# only: the programs' mains live in src/app.

# Modbus/TCP server for the PLC, and the client the simulated PLC uses. Every libmodbus call of
# the product lives in this library.
add_library(pickcell_modbus STATIC modbus/modbus_server.cpp modbus/client_rule.cpp
  modbus/modbus_client.cpp)
target_include_directories(pickcell_modbus PUBLIC ${PROJECT_SOURCE_DIR}/drivers
  ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pickcell_modbus PUBLIC pickcell_cell Threads::Threads
  PRIVATE PkgConfig::MODBUS pickcell_warnings)
add_subdirectory(camera)
