# pickcell-bench-cell: the cell service measured from outside (README: "Performance").
add_executable(pickcell-bench-cell ${CMAKE_CURRENT_LIST_DIR}/cell_benchmark_main.cpp)
target_link_libraries(pickcell-bench-cell PRIVATE pickcell_app PkgConfig::MODBUS pickcell_warnings)
target_compile_definitions(pickcell-bench-cell PRIVATE PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PICKCELLD_BINARY="$<TARGET_FILE:pickcelld>")
add_dependencies(pickcell-bench-cell pickcelld)
