magloc_module(estimate DEPS magloc_core)
