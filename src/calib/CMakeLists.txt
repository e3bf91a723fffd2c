magloc_module(calib DEPS magloc_localize magloc_physics magloc_sensors Ceres::ceres fmt::fmt yaml-cpp)
