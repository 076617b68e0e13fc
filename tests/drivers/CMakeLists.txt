tdh_add_existing_subdirs(camera gige modbus can http)
