magloc_module(calib DEPS magloc_bus magloc_physics magloc_sensors magloc_lcmtypes Ceres::ceres fmt::fmt yaml-cpp)
