# Fuzz harnesses (README "Development"; ci-fuzz.sh runs them in CI). Each fuzz_<name>.cpp defines
# LLVMFuzzerTestOneInput. In every build it is linked with replay_main.cpp into replay_<name>, a
# plain program that the test fuzz.<name>.Replay runs on its seed corpus (corpus/<name>) and on
# the inputs of every crash found so far (regressions/<name>, kept forever). With PICKCELL_FUZZ
# (the clang preset `fuzz`) it is also linked with libFuzzer into fuzz_<name>.
function(pickcell_fuzz_harness name)
  set(source ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  add_executable(replay_${name} ${source} replay_main.cpp)
  target_link_libraries(replay_${name} PRIVATE ${ARGN} pickcell_warnings)
  target_compile_definitions(replay_${name} PRIVATE PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME fuzz.${name}.Replay COMMAND replay_${name}
    ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  set_tests_properties(fuzz.${name}.Replay PROPERTIES TIMEOUT 120 LABELS fuzz)
  if(PICKCELL_FUZZ)
    add_executable(fuzz_${name} ${source})
    target_link_libraries(fuzz_${name} PRIVATE ${ARGN} pickcell_warnings)
    target_compile_definitions(fuzz_${name} PRIVATE PICKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endif()
endfunction()

pickcell_fuzz_harness(modbus pickcell_modbus pickcell_cell)
pickcell_fuzz_harness(dataset pickcell_calibration)
pickcell_fuzz_harness(config pickcell_service)
