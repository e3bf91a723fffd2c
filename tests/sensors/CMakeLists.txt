# Tests for src/sensors (added by the issue that builds it).
