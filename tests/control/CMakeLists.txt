# Tests for src/control (added by the issue that builds it).
