# ctest script: `cmake --install` into a DESTDIR puts the binary, the unit and the example
# configuration where the README says, and the installed unit passes systemd-analyze verify.
# Arguments: -DBUILD_DIR=... -DWORK_DIR=... -DPREFIX=...
file(REMOVE_RECURSE ${WORK_DIR})
execute_process(COMMAND ${CMAKE_COMMAND} -E env DESTDIR=${WORK_DIR}
  ${CMAKE_COMMAND} --install ${BUILD_DIR} RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed: ${rc}")
endif()
set(root ${WORK_DIR}${PREFIX})
foreach(f bin/pickcelld bin/pickcell bin/pickcell-sim-plc lib/systemd/system/pickcelld.service
    share/pickcell/config/pickcelld.yaml share/pickcell/config/sim-calibration.yaml
    share/pickcell/config/work-target.yaml share/pickcell/config/real-cell.example.yaml)
  if(NOT EXISTS ${root}/${f})
    message(FATAL_ERROR "not installed: ${root}/${f}")
  endif()
endforeach()
# The installed example configuration is complete on its own.
execute_process(COMMAND ${root}/bin/pickcelld --config ${root}/share/pickcell/config/pickcelld.yaml
  --check RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "installed pickcelld.yaml does not validate: ${rc}")
endif()
file(READ ${root}/lib/systemd/system/pickcelld.service unit)
string(FIND "${unit}" "ExecStart=${PREFIX}/bin/pickcelld --config /etc/pickcell/pickcelld.yaml" at)
if(at EQUAL -1)
  message(FATAL_ERROR "installed unit does not start ${PREFIX}/bin/pickcelld")
endif()
find_program(ANALYZE systemd-analyze)
if(ANALYZE)
  # verify needs ExecStart to exist: the DESTDIR copy of the binary stands in.
  string(REPLACE "ExecStart=${PREFIX}/bin/pickcelld" "ExecStart=${root}/bin/pickcelld" unit "${unit}")
  file(WRITE ${WORK_DIR}/verify/pickcelld.service "${unit}")
  execute_process(COMMAND ${ANALYZE} verify --man=no ${WORK_DIR}/verify/pickcelld.service
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0 OR out MATCHES "pickcelld.service")
    message(FATAL_ERROR "systemd-analyze verify: ${rc} ${out}")
  endif()
endif()
file(REMOVE_RECURSE ${WORK_DIR})
