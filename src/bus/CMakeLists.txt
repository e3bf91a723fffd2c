magloc_module(bus DEPS magloc_localize magloc_control magloc_lcmtypes Threads::Threads)
