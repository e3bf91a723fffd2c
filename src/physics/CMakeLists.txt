magloc_module(physics DEPS magloc_core)
