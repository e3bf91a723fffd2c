# Firmware core tests (host build, cross-compile check).
