# lib/ is pure: no threads, sockets, clocks or DDS; the only file I/O is loading model files.
magcal_add_subdirectories(core geo field calib sim telemetry)
