# Host tools (e.g. the coil table generator) are added here.
