magloc_module(control DEPS magloc_localize magloc_physics magloc_estimate fmt::fmt)
