# All device I/O. One library per kind of device, each with its own directory.
tdh_add_existing_subdirs(clock camera modbus can http)
