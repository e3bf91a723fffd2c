# Tests for src/bench (added by the issue that builds it).
