# `magloc replay` as a library: the runtime over the replay devices of a log, the simulated
# sensors of Table 3-5 #16, and the scoring and live comparison of the replayed estimates.
magloc_module(replay DEPS magloc_runtime magloc_calib magloc_bus magloc_lcmtypes fmt::fmt)
