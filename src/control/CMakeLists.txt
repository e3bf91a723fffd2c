magloc_module(control DEPS magloc_localize magloc_physics fmt::fmt)
