magloc_module(bus DEPS magloc_localize magloc_lcmtypes Threads::Threads)
