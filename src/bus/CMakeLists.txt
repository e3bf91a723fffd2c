magloc_module(bus DEPS magloc_localize magloc_lcmtypes fmt::fmt Threads::Threads)
