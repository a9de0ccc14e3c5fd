# Unit files, socket, udev rule, sysusers/tmpfiles entries; installed in the
# FHS places for the prefix (with DESTDIR honoured by cmake --install).
include(GNUInstallDirs)
set(GYROD_UNITDIR "lib/systemd/system" CACHE PATH "systemd system unit directory (relative to the prefix)")
set(GYROD_UDEVDIR "lib/udev/rules.d" CACHE PATH "udev rules directory (relative to the prefix)")
# The unit names the installed binary. (file(READ) is not a dependency by
# itself: an edited unit must reconfigure.)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS gyrod.service gyrod-wait-calibrated.service
             gyrod-exporter.service)
file(READ gyrod.service unit)
string(REPLACE "/usr/sbin/gyrod" "${CMAKE_INSTALL_FULL_SBINDIR}/gyrod" unit "${unit}")
string(REPLACE "/etc/gyrod/" "${CMAKE_INSTALL_FULL_SYSCONFDIR}/gyrod/" unit "${unit}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/gyrod.service "${unit}")
file(READ gyrod-wait-calibrated.service wait_unit)
string(REPLACE "/usr/bin/gyroctl" "${CMAKE_INSTALL_FULL_BINDIR}/gyroctl" wait_unit "${wait_unit}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/gyrod-wait-calibrated.service "${wait_unit}")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gyrod.service ${CMAKE_CURRENT_BINARY_DIR}/gyrod-wait-calibrated.service
              gyrod.socket gyrod-calibrated.target DESTINATION ${GYROD_UNITDIR})
file(READ gyrod-exporter.service exporter_unit)
string(REPLACE "/usr/bin/gyrod-exporter" "${CMAKE_INSTALL_FULL_BINDIR}/gyrod-exporter" exporter_unit "${exporter_unit}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/gyrod-exporter.service "${exporter_unit}")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gyrod-exporter.service gyrod-exporter.socket DESTINATION ${GYROD_UNITDIR}
        COMPONENT exporter)
install(FILES 70-gyrod.rules DESTINATION ${GYROD_UDEVDIR})
install(FILES gyrod.sysusers DESTINATION lib/sysusers.d RENAME gyrod.conf)
install(FILES gyrod.tmpfiles DESTINATION lib/tmpfiles.d RENAME gyrod.conf)
install(FILES gyrod-realtime.conf.example ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
