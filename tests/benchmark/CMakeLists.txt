# Benchmark programs: they print numbers; they are not tests.
add_library(pickcell_bench_opencv STATIC opencv_handeye.cpp)
target_include_directories(pickcell_bench_opencv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pickcell_bench_opencv PUBLIC pickcell_geometry ${OpenCV_LIBS}
  PRIVATE pickcell_warnings)

add_executable(pickcell-bench-calibration calibration_benchmark_main.cpp)
target_link_libraries(pickcell-bench-calibration PRIVATE pickcell_bench_opencv pickcell_sim
  pickcell_calibration pickcell_warnings)

# pickcell-bench-cell: the cell service measured from outside, as a PLC sees it.
# Two daemons, records off and on, the latter polled like a browser on its status page.
add_executable(pickcell-bench-cell cell_benchmark_main.cpp cell_bench_daemon.cpp status_poller.cpp
  records_cost.cpp)
target_link_libraries(pickcell-bench-cell PRIVATE pickcell_service pickcell_sim PkgConfig::MODBUS
  PkgConfig::HTTPLIB pickcell_warnings)
target_compile_definitions(pickcell-bench-cell PRIVATE PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PICKCELLD_BINARY="$<TARGET_FILE:pickcelld>")
add_dependencies(pickcell-bench-cell pickcelld)
target_include_directories(pickcell-bench-cell PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/free_port.hpp

# pickcell-bench-commissioning: capture and solve times, and Modbus reads during a solve.
add_executable(pickcell-bench-commissioning commissioning_benchmark_main.cpp)
target_link_libraries(pickcell-bench-commissioning PRIVATE pickcell_service pickcell_sim PkgConfig::MODBUS pickcell_warnings)
target_compile_definitions(pickcell-bench-commissioning PRIVATE PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PICKCELLD_BINARY="$<TARGET_FILE:pickcelld>")
add_dependencies(pickcell-bench-commissioning pickcelld)
target_include_directories(pickcell-bench-commissioning PRIVATE ${PROJECT_SOURCE_DIR}/tests)

# pickcell-bench-uncertainty: is the reported sigma honest? Coverage of the actual error by 3 sigma
# over many seeds of scene families the solver was not tuned on.
add_executable(pickcell-bench-uncertainty uncertainty_benchmark_main.cpp)
target_link_libraries(pickcell-bench-uncertainty PRIVATE pickcell_sim pickcell_calibration
  pickcell_warnings)

# pickcell-bench-detection: detection time per image (found, and no target) and found counts.
add_executable(pickcell-bench-detection detection_benchmark_main.cpp)
target_include_directories(pickcell-bench-detection PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(pickcell-bench-detection PRIVATE pickcell_sim pickcell_vision pickcell_warnings)
target_compile_definitions(pickcell-bench-detection PRIVATE PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
