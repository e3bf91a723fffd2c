magloc_test(core_test SOURCES rig_test.cpp validate_io_test.cpp DEPS magloc_core)
