# The synthetic cell: scene generation and dataset writing on top of the core's renderer.
file(GLOB synth_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER synth_sources EXCLUDE REGEX ".*_main\\.cpp$")
if(NOT synth_sources)
  add_library(pickcell_synth INTERFACE)
  return()
endif()
add_library(pickcell_synth STATIC ${synth_sources})
target_include_directories(pickcell_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pickcell_synth PUBLIC pickcell_calibration PRIVATE pickcell_warnings)

# The command-line generator of synthetic datasets (README: "Synthetic cell").
add_executable(pickcell-synth ${CMAKE_CURRENT_SOURCE_DIR}/synthcell_main.cpp)
target_link_libraries(pickcell-synth PRIVATE pickcell_synth pickcell_warnings)
