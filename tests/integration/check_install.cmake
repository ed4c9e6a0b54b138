# ctest script: `cmake --install --prefix P` into a DESTDIR puts the programs, man pages,
# completion and example configuration under P and the unit in systemd's directory (P = /usr) or
# under P (any other prefix), with the ExecStart of P whatever the build was configured with; the
# package-only component holds a complete /etc/pickcell; the installed unit passes verify.
# Arguments: -DBUILD_DIR=... -DWORK_DIR=... -DSYSTEMD_DIR=(systemd's unit directory)
#            -DUDEV_DIR=(udev's rules directory) -DMAN_PAGES=ON|OFF
set(programs pickcell pickcelld pickcell-sim-plc pickcell-camera-probe pickcell-synth)
file(REMOVE_RECURSE ${WORK_DIR})

function(install_into destdir prefix)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env DESTDIR=${destdir}
    ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} ${ARGN}
    RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "cmake --install --prefix ${prefix} ${ARGN} failed: ${rc} ${err}")
  endif()
endfunction()

function(expect_files root)
  foreach(f ${ARGN})
    if(NOT EXISTS ${root}/${f})
      message(FATAL_ERROR "not installed: ${root}/${f}")
    endif()
  endforeach()
endfunction()

function(expect_exec_start unit_file prefix)
  if(NOT EXISTS ${unit_file})
    message(FATAL_ERROR "no unit at ${unit_file} (prefix ${prefix})")
  endif()
  file(READ ${unit_file} unit)
  string(FIND "${unit}" "\nExecStart=${prefix}/bin/pickcelld --config /etc/pickcell/pickcelld.yaml\n" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${unit_file} does not start ${prefix}/bin/pickcelld")
  endif()
endfunction()

# The prefix of a Debian system: the unit and the udev rule go to the system's directories.
set(usr ${WORK_DIR}/usr-prefix)
install_into(${usr} /usr)
set(installed)
foreach(p ${programs})
  list(APPEND installed usr/bin/${p} usr/share/bash-completion/completions/${p})
  if(MAN_PAGES)
    list(APPEND installed usr/share/man/man1/${p}.1.gz)
  endif()
endforeach()
expect_files(${usr} ${installed} usr/share/pickcell/config/pickcelld.yaml
  usr/share/pickcell/config/sim-calibration.yaml usr/share/pickcell/config/work-target.yaml
  usr/share/pickcell/config/real-cell.example.yaml usr/share/doc/pickcell/README.md
  usr/share/pickcell/systemd/v4l2-camera.conf ${UDEV_DIR}/70-pickcell-usb3vision.rules)
expect_exec_start(${usr}${SYSTEMD_DIR}/pickcelld.service /usr)
if(EXISTS ${usr}/etc)
  message(FATAL_ERROR "cmake --install wrote /etc: it must never touch a cell's configuration")
endif()

# Any other prefix: everything under it, the unit naming it.
set(opt ${WORK_DIR}/opt-prefix)
install_into(${opt} /opt/pickcell)
expect_files(${opt}/opt/pickcell bin/pickcelld lib/udev/rules.d/70-pickcell-usb3vision.rules)
expect_exec_start(${opt}/opt/pickcell/lib/systemd/system/pickcelld.service /opt/pickcell)

# The installed example configuration is complete on its own.
set(root ${usr}/usr)
execute_process(COMMAND ${root}/bin/pickcelld --config ${root}/share/pickcell/config/pickcelld.yaml
  --check RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "installed pickcelld.yaml does not validate: ${rc} ${err}")
endif()

# The package's /etc/pickcell (component deb): the simulated cell with its state in the unit's
# StateDirectory, and every file it names beside it.
set(deb ${WORK_DIR}/deb-component)
install_into(${deb} /usr --component deb)
file(READ ${deb}/etc/pickcell/pickcelld.yaml packaged)
if(NOT packaged MATCHES "\nstate_directory: /var/lib/pickcell\n")
  message(FATAL_ERROR "the packaged pickcelld.yaml does not keep its state in /var/lib/pickcell")
endif()
execute_process(COMMAND ${root}/bin/pickcelld --config ${deb}/etc/pickcell/pickcelld.yaml --check
  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the packaged /etc/pickcell/pickcelld.yaml does not validate: ${rc} ${err}")
endif()
expect_files(${deb} usr/share/doc/pickcell/copyright usr/share/doc/pickcell/changelog.Debian.gz)

find_program(ANALYZE systemd-analyze)
if(ANALYZE)
  # verify needs ExecStart to exist: the DESTDIR copy of the binary stands in.
  file(READ ${usr}${SYSTEMD_DIR}/pickcelld.service unit)
  string(REPLACE "ExecStart=/usr/bin/pickcelld" "ExecStart=${root}/bin/pickcelld" unit "${unit}")
  file(WRITE ${WORK_DIR}/verify/pickcelld.service "${unit}")
  execute_process(COMMAND ${ANALYZE} verify --man=no ${WORK_DIR}/verify/pickcelld.service
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0 OR out MATCHES "pickcelld.service")
    message(FATAL_ERROR "systemd-analyze verify: ${rc} ${out}")
  endif()
endif()
file(REMOVE_RECURSE ${WORK_DIR})
