magloc_module(sensors DEPS magloc_physics fmt::fmt)
