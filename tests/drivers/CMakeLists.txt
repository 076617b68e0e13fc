tdh_add_existing_subdirs(camera modbus can http)
