file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER app_sources EXCLUDE REGEX ".*_main\\.cpp$")
if(NOT app_sources)
  set(app_sources ${PROJECT_SOURCE_DIR}/src/calibration/status.cpp)  # until the app has sources
endif()
add_library(pickcell_app STATIC ${app_sources})
target_include_directories(pickcell_app PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(pickcell_app PUBLIC pickcell_calibration yaml-cpp PRIVATE pickcell_warnings)

add_executable(pickcell pickcell_main.cpp)
target_link_libraries(pickcell PRIVATE pickcell_app pickcell_warnings)
install(TARGETS pickcell RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
