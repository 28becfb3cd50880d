# Installation layout and the Debian package (CPack DEB) of vibfused.
#
#   cmake --install build [--prefix /usr]            binary, unit, config, docs
#   make package   (= cd build && cpack -G DEB)       build/vibfuse_<version>_<arch>.deb
#
# Layout (prefix P, /usr for the package):
#   P/bin/vibfused                        the daemon (daemon/CMakeLists.txt installs it)
#   P/lib/systemd/system/vibfused.service the unit, with its paths rewritten for prefix P
#   /etc/vibfuse/vibfused.yaml            config/examples/simulated.yaml (a dpkg conffile)
#   P/share/doc/vibfuse/                  README.md, docs/*.md, examples/*.yaml
# The unit runs with DynamicUser= and StateDirectory=, so there are no sysusers.d or tmpfiles.d
# files to install. The config lives in /etc/vibfuse whatever the prefix, because the unit's
# ConfigurationDirectory=vibfuse is always /etc/vibfuse.

include(GNUInstallDirs)

set(VIBFUSE_INSTALL_CONFDIR "/etc/vibfuse" CACHE PATH
    "Where the daemon's configuration is installed (the unit reads /etc/vibfuse/vibfused.yaml)")

# The unit names /usr/bin/vibfused and /usr/share/doc/vibfuse. Rewrite them for the prefix used
# at install time (not at configure time: cpack installs with its own prefix, /usr).
install(CODE "set(_vibfuse_unit_src \"${CMAKE_SOURCE_DIR}/systemd/vibfused.service\")")
install(CODE [[
  file(READ "${_vibfuse_unit_src}" _unit)
  string(REPLACE "/usr/bin/vibfused" "${CMAKE_INSTALL_PREFIX}/bin/vibfused" _unit "${_unit}")
  string(REPLACE "/usr/share/doc/vibfuse" "${CMAKE_INSTALL_PREFIX}/share/doc/vibfuse" _unit
                 "${_unit}")
  set(_dir "$ENV{DESTDIR}${CMAKE_INSTALL_PREFIX}/lib/systemd/system")
  message(STATUS "Installing: ${_dir}/vibfused.service")
  file(MAKE_DIRECTORY "${_dir}")
  file(WRITE "${_dir}/vibfused.service" "${_unit}")
]])

install(FILES ${CMAKE_SOURCE_DIR}/config/examples/simulated.yaml
        DESTINATION ${VIBFUSE_INSTALL_CONFDIR} RENAME vibfused.yaml PERMISSIONS OWNER_READ
        OWNER_WRITE GROUP_READ WORLD_READ)
file(GLOB _vibfuse_docs ${CMAKE_SOURCE_DIR}/docs/*.md)
install(FILES ${CMAKE_SOURCE_DIR}/README.md ${_vibfuse_docs}
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/vibfuse)
file(GLOB _vibfuse_examples ${CMAKE_SOURCE_DIR}/config/examples/*.yaml)
install(FILES ${_vibfuse_examples} DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/vibfuse/examples)

# ---- CPack: one .deb ----
set(CPACK_PACKAGE_NAME "vibfuse")
set(CPACK_PACKAGE_VENDOR "vibfuse")
set(CPACK_PACKAGE_CONTACT "vibfuse maintainers <vibfuse@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "vibration condition-monitoring daemon fusing piezo and quartz accelerometers")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR "DEB")
# /etc/vibfuse is an absolute destination: stage through DESTDIR so it lands under the package
# root. With DESTDIR staging cpack installs with CPACK_INSTALL_PREFIX (not the build's
# CMAKE_INSTALL_PREFIX), which the unit rewrite above then sees as its prefix.
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX "/usr")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
# The package carries a stripped binary (the build tree keeps the debug info).
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION "misc")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "prometheus")
# Runtime library dependencies: computed by dpkg-shlibdeps from the binary when it is installed
# (dpkg-dev), so they follow what vibfused really links; otherwise the list dpkg-shlibdeps gave
# for the Debian 12 build (without the version bounds).
# A cross build (docs/arm64.md) names the target's Debian architecture (CPack would take the
# build machine's) and uses the list: dpkg-shlibdeps reads the build machine's dpkg database, which
# has no arm64 libraries. tools/ci-arm64.sh checks that list against the arm64 binary's NEEDED
# entries and the sysroot's dpkg database, and installs the package into the arm64 root.
if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR STREQUAL "aarch64")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "arm64")
endif()
find_program(VIBFUSE_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(VIBFUSE_DPKG_SHLIBDEPS AND NOT CMAKE_CROSSCOMPILING)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
else()
  set(CPACK_DEBIAN_PACKAGE_DEPENDS
      "libc6, libstdc++6, libgcc-s1, libfmt9, libspdlog1.10, libyaml-cpp0.7, libprometheus-cpp-core1.0, libssl3, libmodbus5, libsystemd0, libmosquitto1")
endif()
# The config is the operator's: dpkg keeps local edits on upgrade (conffile); the postinst
# reloads systemd so the unit is seen.
set(_vibfuse_pkg_dir ${CMAKE_BINARY_DIR}/packaging)
file(WRITE ${_vibfuse_pkg_dir}/conffiles "${VIBFUSE_INSTALL_CONFDIR}/vibfused.yaml\n")
file(WRITE ${_vibfuse_pkg_dir}/postinst
     "#!/bin/sh\nset -e\nif [ -d /run/systemd/system ]; then systemctl daemon-reload || true; fi\n")
file(CHMOD ${_vibfuse_pkg_dir}/postinst PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE
     GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA "${_vibfuse_pkg_dir}/conffiles;${_vibfuse_pkg_dir}/postinst")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
