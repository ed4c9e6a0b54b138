file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER app_sources EXCLUDE REGEX ".*_main\\.cpp$")
# ViSP 3.5's headers do not parse as C++20; the file that includes them is C++17 (see src/).
file(GLOB app_visp_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_visp.cpp)
set_source_files_properties(${app_visp_sources} PROPERTIES COMPILE_OPTIONS "-std=c++17")
add_library(pickcell_app STATIC ${app_sources})
target_include_directories(pickcell_app PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pickcell_app PUBLIC pickcell_calibration yaml-cpp Threads::Threads
  PRIVATE pickcell_warnings)

add_executable(pickcell pickcell_main.cpp)
target_link_libraries(pickcell PRIVATE pickcell_app pickcell_warnings)
install(TARGETS pickcell RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
