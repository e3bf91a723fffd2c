magloc_module(hw DEPS nlohmann_json::nlohmann_json magloc_sensors magloc_physics PkgConfig::LIBUSB magloc_firmware_core Threads::Threads)
