magloc_module(control DEPS magloc_localize)
