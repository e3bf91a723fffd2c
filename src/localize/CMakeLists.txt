magloc_module(localize DEPS magloc_sensors Ceres::ceres fmt::fmt)
