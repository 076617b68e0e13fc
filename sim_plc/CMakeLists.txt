# The soft PLC and the simulated world. Each part is its own library so the
# calibration tools can use the world without the PLC.
tdh_add_existing_subdirs(world render feed plc)
