magloc_module(hw DEPS magloc_sensors magloc_physics PkgConfig::LIBUSB magloc_firmware_core Threads::Threads)
