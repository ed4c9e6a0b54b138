# Benchmark programs: they print numbers; they are not tests.
add_library(pickcell_bench_opencv STATIC opencv_handeye.cpp)
target_include_directories(pickcell_bench_opencv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pickcell_bench_opencv PUBLIC pickcell_geometry ${OpenCV_LIBS}
  PRIVATE pickcell_warnings)

add_executable(pickcell-bench-calibration calibration_benchmark_main.cpp)
target_link_libraries(pickcell-bench-calibration PRIVATE pickcell_bench_opencv pickcell_synth
  pickcell_calibration pickcell_warnings)
include(${CMAKE_CURRENT_SOURCE_DIR}/cell_benchmark.cmake OPTIONAL)
