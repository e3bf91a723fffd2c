# A simulated levitation run: the world behind the device interfaces, the localizers and the
# runtime, from one validated config.
magloc_module(sim DEPS magloc_runtime magloc_world magloc_calib magloc_localize magloc_physics fmt::fmt
  nlohmann_json::nlohmann_json)
