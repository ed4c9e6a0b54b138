# The Debian package: `cpack -G DEB` in the build directory writes pickcell_VERSION-1_ARCH.deb
# (tests/package/check-package.sh builds, lints, installs and purges it). Included at the end of
# the top-level CMakeLists.txt, after every install rule.
#
# What it holds: everything `cmake --install` installs with the prefix /usr (programs, man pages,
# completion, the unit in /lib/systemd/system, the udev rule, the sysctl drop-in
# /usr/lib/sysctl.d/60-pickcell.conf, examples, README), plus component
# "deb": /etc/pickcell (conffiles, see src/app/CMakeLists.txt), the Debian copyright file,
# changelog.Debian.gz and the lintian overrides.
set(pickcell_packaging ${CMAKE_CURRENT_LIST_DIR})
set(PICKCELL_PACKAGE_MAINTAINER "pickcell maintainers <maintainers@users.noreply.pickcell.example>"
  CACHE STRING "The package's Maintainer field and changelog signature")
set(PICKCELL_DEB_RELEASE 1 CACHE STRING "The Debian revision of the package")
set(PICKCELL_DEB_VERSION ${PROJECT_VERSION}-${PICKCELL_DEB_RELEASE})

configure_file(${pickcell_packaging}/changelog.Debian.in
  ${CMAKE_BINARY_DIR}/packaging/changelog.Debian @ONLY)
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/packaging/changelog.Debian.gz
  COMMAND gzip -9nkf ${CMAKE_BINARY_DIR}/packaging/changelog.Debian
  DEPENDS ${CMAKE_BINARY_DIR}/packaging/changelog.Debian VERBATIM)
add_custom_target(pickcell-changelog ALL DEPENDS ${CMAKE_BINARY_DIR}/packaging/changelog.Debian.gz)
install(FILES ${pickcell_packaging}/copyright ${CMAKE_BINARY_DIR}/packaging/changelog.Debian.gz
  DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT deb EXCLUDE_FROM_ALL)
# lintian: each override says why in the file.
install(FILES ${pickcell_packaging}/lintian-overrides DESTINATION ${CMAKE_INSTALL_DATADIR}/lintian/overrides
  RENAME pickcell COMPONENT deb EXCLUDE_FROM_ALL)

# Maintainer scripts: daemon-reload, stop on removal, restart on upgrade; never enable or start.
foreach(script postinst prerm postrm)
  configure_file(${pickcell_packaging}/${script} ${CMAKE_BINARY_DIR}/packaging/${script} COPYONLY)
endforeach()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME pickcell)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "${PICKCELL_PACKAGE_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "${PICKCELL_PACKAGE_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_RELEASE ${PICKCELL_DEB_RELEASE})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
  "vision-guided robot picking cell controller
pickcell calibrates a fixed camera against a robot (hand-eye calibration by
least squares on pixel reprojection error) and runs the pick cycle for a PLC:
image, work-piece pose by PnP, flange setpoint in Modbus/TCP registers.

The package holds the pickcelld service (a hardened systemd unit, not enabled
on installation), the pickcell command-line tool, a simulated PLC, a camera
probe and a synthetic dataset generator. /etc/pickcell holds a simulated
cell's configuration to start from; the manual is
/usr/share/doc/pickcell/README.md.")
# Depends from the programs' shared libraries (dpkg-shlibdeps).
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_STRIP_FILES ON)
# The unit, the udev rule and /etc/pickcell have absolute destinations: stage with DESTDIR, and
# install with the prefix /usr whatever CMAKE_INSTALL_PREFIX the tree was configured with.
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_DEFAULT_DIRECTORY_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ
  GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
# Everything a plain install holds, then the package-only component.
set(CPACK_INSTALL_CMAKE_PROJECTS "${CMAKE_BINARY_DIR};pickcell;ALL;/"
  "${CMAKE_BINARY_DIR};pickcell;deb;/")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_BINARY_DIR}/packaging/conffiles
  ${CMAKE_BINARY_DIR}/packaging/postinst ${CMAKE_BINARY_DIR}/packaging/prerm
  ${CMAKE_BINARY_DIR}/packaging/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
