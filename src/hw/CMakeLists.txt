magloc_module(hw DEPS magloc_sensors PkgConfig::LIBUSB magloc_firmware_core Threads::Threads)
