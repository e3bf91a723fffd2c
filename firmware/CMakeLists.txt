# Firmware: portable core (no Arduino headers) built for the host, plus the Due sketch.
# The firmware issue fills this in; magloc_firmware_core is linked by src/hw.
add_library(magloc_firmware_core INTERFACE)
