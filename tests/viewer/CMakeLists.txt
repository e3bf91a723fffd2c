# Tests for src/viewer (added by the issue that builds it).
