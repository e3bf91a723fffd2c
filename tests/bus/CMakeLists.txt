# Tests for src/bus (added by the issue that builds it).
