# Installation (`cmake --install`) and the Debian package (`cpack -G DEB`).
#   /usr/bin/tdh-vision (+ tdh-regs, tdh-calib, tdh-simplc: their own install rules)
#   /etc/tdh-vision/vision.yaml, register_map.yaml   (conffiles: an upgrade keeps local edits)
#   /lib/systemd/system/tdh-vision.service
#   /usr/share/doc/tdh-vision/operations.md, register_map.md, register_tags.csv,
#     register_map_can.md, register_map.dbc (the unit's Documentation= and
#     docs/operations.md name this directory: the package's name, not the
#     CMake project's, which CMAKE_INSTALL_DOCDIR would give)
#   /var/lib/tdh-vision/ (model.yaml, calibration samples) is created by postinst.
include(GNUInstallDirs)

install(FILES ${TDH_SOURCE_DIR}/config/vision.yaml ${TDH_SOURCE_DIR}/config/register_map.yaml
  DESTINATION /etc/tdh-vision OPTIONAL)
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/tdh-vision.service DESTINATION /lib/systemd/system)
set(TDH_PACKAGE_DOCDIR ${CMAKE_INSTALL_DATAROOTDIR}/doc/tdh-vision)
install(FILES ${TDH_SOURCE_DIR}/docs/operations.md ${TDH_SOURCE_DIR}/docs/register_map.md
  ${TDH_SOURCE_DIR}/docs/register_tags.csv ${TDH_SOURCE_DIR}/docs/register_map_can.md
  ${TDH_SOURCE_DIR}/docs/register_map.dbc
  DESTINATION ${TDH_PACKAGE_DOCDIR} OPTIONAL)

set(CPACK_PACKAGE_NAME tdh-vision)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "TDH Vision team <tdh-vision@example.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Stereo vision box for the top deck handler pipe robot")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_GENERATOR DEB)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# Runtime libraries resolved by dpkg-shlibdeps from the binaries.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_CURRENT_SOURCE_DIR}/postinst ${CMAKE_CURRENT_SOURCE_DIR}/prerm ${CMAKE_CURRENT_BINARY_DIR}/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/conffiles "/etc/tdh-vision/vision.yaml\n/etc/tdh-vision/register_map.yaml\n")
include(CPack)
