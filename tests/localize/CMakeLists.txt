# Tests for src/localize (added by the issue that builds it).
