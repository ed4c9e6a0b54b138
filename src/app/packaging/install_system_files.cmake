# Install-time part of `cmake --install` (and of cpack): the files that belong in directories
# of systemd and udev rather than under the prefix. The unit is written for the prefix being
# installed to, not the one configured, so `cmake --install build --prefix P` gives a unit whose
# ExecStart is P/bin/pickcelld. Set by the install(CODE) that includes this file:
#   PICKCELL_UNIT_SOURCE   systemd/pickcelld.service (names /usr/bin and /usr/share/doc/pickcell)
#   PICKCELL_UDEV_RULE     the udev rule file
#   PICKCELL_UNIT_WORK     a build-tree directory to write the rewritten unit to
#   PICKCELL_UNIT_DIR, PICKCELL_UDEV_RULES_DIR  chosen at configure time, or empty for: the
#                          system's own directory (below) with the prefix /usr, and
#                          PREFIX/lib/systemd/system, PREFIX/lib/udev/rules.d with any other
#   PICKCELL_SYSTEMD_DIR   pkg-config's systemdsystemunitdir (/lib/systemd/system on Debian 12)
#   PICKCELL_UDEV_DIR      pkg-config's udevdir + /rules.d (/lib/udev/rules.d on Debian 12)
#   PICKCELL_BINDIR, PICKCELL_DOCDIR  GNUInstallDirs' (relative to the prefix unless absolute)
# The sysctl drop-in 60-pickcell.conf (GigE receive buffers) goes to PREFIX/lib/sysctl.d:
# /usr/lib/sysctl.d for the package, /usr/local/lib/sysctl.d also read by systemd-sysctl.
set(prefix "${CMAKE_INSTALL_PREFIX}")
string(REGEX REPLACE "(.)/+$" "\\1" prefix "${prefix}")

# systemd also searches /usr/local/lib/systemd/system; udev reads no rules under /usr/local, and
# other prefixes need a link or a copy for either.
function(system_dir out_var chosen system_default under_prefix)
  if(chosen)
    set(${out_var} "${chosen}" PARENT_SCOPE)
  elseif(prefix STREQUAL "/usr")
    set(${out_var} "${system_default}" PARENT_SCOPE)
  else()
    set(${out_var} "${prefix}/${under_prefix}" PARENT_SCOPE)
  endif()
endfunction()
system_dir(unit_dir "${PICKCELL_UNIT_DIR}" "${PICKCELL_SYSTEMD_DIR}" lib/systemd/system)
system_dir(udev_dir "${PICKCELL_UDEV_RULES_DIR}" "${PICKCELL_UDEV_DIR}" lib/udev/rules.d)

foreach(dir BINDIR DOCDIR)
  if(NOT IS_ABSOLUTE "${PICKCELL_${dir}}")
    set(PICKCELL_${dir} "${prefix}/${PICKCELL_${dir}}")
  endif()
endforeach()

file(READ "${PICKCELL_UNIT_SOURCE}" unit)
foreach(pattern "ExecStart=/usr/bin/pickcelld " "file:///usr/share/doc/pickcell/")
  string(FIND "${unit}" "${pattern}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${PICKCELL_UNIT_SOURCE}: expected '${pattern}' to rewrite for ${prefix}")
  endif()
endforeach()
string(REPLACE "ExecStart=/usr/bin/pickcelld " "ExecStart=${PICKCELL_BINDIR}/pickcelld "
  unit "${unit}")
string(REPLACE "file:///usr/share/doc/pickcell/" "file://${PICKCELL_DOCDIR}/"
  unit "${unit}")
file(WRITE "${PICKCELL_UNIT_WORK}/pickcelld.service" "${unit}")
# file(INSTALL) honours DESTDIR and records the file in install_manifest.txt.
file(INSTALL DESTINATION "${unit_dir}" TYPE FILE PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ
  WORLD_READ FILES "${PICKCELL_UNIT_WORK}/pickcelld.service")
file(INSTALL DESTINATION "${udev_dir}" TYPE FILE PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ
  WORLD_READ FILES "${PICKCELL_UDEV_RULE}")
file(INSTALL DESTINATION "${prefix}/lib/sysctl.d" TYPE FILE PERMISSIONS OWNER_READ OWNER_WRITE
  GROUP_READ WORLD_READ FILES "${CMAKE_CURRENT_LIST_DIR}/60-pickcell.conf")
